"""One error shape for REST and websocket: ``{code, field, message, allowed}`` (docs/protocol.md §1).

:func:`api_error` is the one mapping from a refusal to that shape: the core's ``ConfigError`` (a refused
value) and ``RunError`` (a refused run file), a pydantic ``ValidationError`` (of a configuration or of a
message) and anything else all become an :class:`ApiError` there, their field spelled by
``omr_core.errors.field_path`` (``lanes[0].k1``).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import iter_route_contexts
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from omr_core.config import RunConfig, config_error_from
from omr_core.errors import CODES, Allowed, ConfigError, as_allowed, field_path
from omr_core.runs import RunError

from .models import ErrorBody

MAX_DEPTH = 32  # deepest JSON nesting accepted in a body or websocket message (a RunConfig needs 5)
STATUS = {
    "invalid_json": 400,
    "too_deep": 400,
    "invalid_message": 422,
    "unknown_field": 422,
    "out_of_range": 422,
    "not_finite": 422,
    "invalid_value": 422,
    "not_found": 404,
    "wrong_state": 409,
    "limit": 409,
    "too_large": 413,
    "unsupported_version": 422,
    "invalid_run": 422,
    "unauthorized": 401,
    "forbidden": 403,
    "method_not_allowed": 405,
    "unsupported_media_type": 415,
    "host_not_allowed": 421,
    "library_full": 507,
    "disk_full": 507,
    "cancelled": 499,
    "starting": 503,
    "internal": 500,
}


class ApiError(Exception):
    """A client mistake, reported with a code, the field, a sentence and what is allowed."""

    def __init__(
        self, code: str, message: str, field: str | None = None, allowed: Allowed | dict[str, Any] | str | None = None
    ) -> None:
        super().__init__(message)
        self.code, self.message, self.field, self.allowed = code, message, field, as_allowed(allowed)

    @property
    def status(self) -> int:
        """HTTP status of this error."""
        return STATUS.get(self.code, 400)

    def to_dict(self) -> dict[str, Any]:
        """The wire form."""
        allowed = None if self.allowed is None else _plain(self.allowed.wire())
        return {"code": self.code, "field": self.field, "message": self.message, "allowed": allowed}


def _plain(value: Any) -> Any:
    """Make ``allowed`` JSON-safe (no NaN/inf, no odd types)."""
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_plain(v) for v in value]
    return str(value)


def _bounds(ctx: dict[str, Any]) -> Allowed | None:
    """The bound of a pydantic ``greater_than``/``less_than`` error's context (``gt``, ``ge``, ``lt``, ``le``)."""
    allowed: dict[str, Any] = {}
    for key, name, flag in (("ge", "min", False), ("gt", "min", True), ("le", "max", False), ("lt", "max", True)):
        if key in ctx:
            allowed[name], allowed[f"exclusive_{name}"] = ctx[key], flag
    return Allowed(**allowed) if allowed else None


def from_pydantic_errors(errors: list[dict[str, Any]], prefix: str | None = None) -> ApiError:
    """Map the first pydantic error to an :class:`ApiError` (all errors are listed in the message)."""
    if not errors:
        return ApiError("invalid_message", "invalid input", prefix)
    first = errors[0]
    kind, ctx = first.get("type", ""), first.get("ctx") or {}
    field = field_path(first.get("loc", ()), prefix)
    text = "; ".join(f"{field_path(e.get('loc', ()), prefix) or 'body'}: {e.get('msg')}" for e in errors[:5])
    if CODES.get(kind) == "unknown_field":
        return ApiError("unknown_field", f"unknown field {field!r}", field)
    if kind in ("json_invalid",):
        return ApiError("invalid_json", f"malformed JSON: {first.get('msg')}", field)
    if CODES.get(kind) == "not_finite" or (kind == "value_error" and "finite" in str(first.get("msg"))):
        return ApiError("not_finite", f"{field}: the value must be a finite number", field)
    if CODES.get(kind) == "out_of_range":
        return ApiError("out_of_range", text, field, _bounds(ctx))
    if kind in ("literal_error", "enum"):
        return ApiError("invalid_value", text, field, Allowed(text=f"one of {ctx.get('expected')}"))
    if kind in ("missing", "model_attributes_type", "dict_type", "union_tag_invalid", "union_tag_not_found"):
        return ApiError("invalid_message", text, field)
    return ApiError("invalid_value", text, field)


def from_validation_error(exc: ValidationError, prefix: str | None = None, tag: Any = None) -> ApiError:
    """Map a pydantic ``ValidationError``; ``tag`` (a union member's tag) is dropped from the locations."""
    errors = exc.errors(include_url=False)
    if tag is not None:
        errors = [{**e, "loc": e["loc"][1:]} if e["loc"][:1] == (tag,) else e for e in errors]
    return from_pydantic_errors(errors, prefix)


def _under(prefix: str | None, field: str | None) -> str | None:
    """``field`` placed under ``prefix`` (both in :func:`field_path`'s spelling); None: ``prefix`` alone."""
    if not prefix:
        return field
    if field is None:
        return prefix
    return f"{prefix}{field}" if field.startswith("[") else f"{prefix}.{field}"


def api_error(
    exc: BaseException,
    prefix: str | None = None,
    *,
    code: str | None = None,
    field: str | None = None,
    allowed: Allowed | dict[str, Any] | None = None,
) -> ApiError:
    """The protocol error of a refusal: the one mapping of every error the server answers with.

    Parameters
    ----------
    exc : BaseException
        An :class:`ApiError` (returned as it is); a ``ConfigError`` or ``RunError`` (its code, field, message
        and ``allowed``); a pydantic ``ValidationError``, of a ``RunConfig`` (read as the config's
        ``ConfigError``: the parameter table's range) or of a message or body (:func:`from_validation_error`);
        anything else is ``internal``.
    prefix : str, optional
        Where the error's field lies in what the client sent (``"lanes[0]"``, ``"config"``, ``"spec"``): put
        in front of the field, unless the field already starts there.
    code : str, optional
        The protocol code instead of the error's own (``invalid_run`` for a file's content).
    field : str, optional
        The field instead of the error's own (a command's argument, e.g. ``"row"``).
    allowed : Allowed or dict, optional
        What is allowed instead of the error's own (a limit of this server's settings).

    Returns
    -------
    ApiError
        With the message led by its field (``"lanes[0].k1: ..."``).
    """
    if isinstance(exc, ApiError):
        return exc
    if isinstance(exc, ValidationError):
        if exc.title != RunConfig.__name__:
            return from_validation_error(exc, prefix)
        exc = config_error_from(exc)
    if isinstance(exc, ConfigError | RunError):
        own = exc.field if field is None else field
        if prefix and own is not None and (own == prefix or own.startswith((f"{prefix}.", f"{prefix}["))):
            prefix = None
        where = _under(prefix, own)
        message = f"{where}: {exc.message}" if where else exc.message
        own_code = exc.code if isinstance(exc, ConfigError) else exc.kind
        return ApiError(code or own_code, message, where, exc.allowed if allowed is None else allowed)
    return ApiError("internal", f"the server failed: {exc!r}", None)


_STRING = re.compile(rb'"(?:[^"\\]++|\\.)*+"', re.DOTALL)
_NOT_BRACKET = bytes(sorted(set(range(256)) - set(b"[]{}")))
_OPEN = np.zeros(256, np.int8)
_OPEN[list(b"[{")], _OPEN[list(b"]}")] = 1, -1


def nesting_depth(raw: bytes | str) -> int:
    """Deepest ``[``/``{`` nesting of a JSON text, in linear time and without recursion.

    Strings are removed first (brackets inside them do not count); what remains is reduced to its brackets,
    whose running sum of +1 (open) and -1 (close) peaks at the depth. Malformed text gets a number too; the
    parser reports it afterwards.
    """
    data = raw.encode("utf-8", "surrogatepass") if isinstance(raw, str) else raw
    brackets = _STRING.sub(b"", data).translate(None, _NOT_BRACKET)
    if not brackets:
        return 0
    return int(np.cumsum(_OPEN[np.frombuffer(brackets, np.uint8)], dtype=np.int64).max())


def check_depth(raw: bytes | str, field: str = "body", limit: int = MAX_DEPTH) -> None:
    """Raise ``too_deep`` (400) if the JSON text nests deeper than ``limit`` (checked before parsing).

    Text with at most ``limit`` opening brackets cannot nest deeper, which settles typical messages at the
    cost of two ``count`` calls.
    """
    opening = ("[", "{") if isinstance(raw, str) else (b"[", b"{")
    if raw.count(opening[0]) + raw.count(opening[1]) <= limit:
        return
    depth = nesting_depth(raw)
    if depth > limit:
        raise ApiError(
            "too_deep", f"the JSON nests {depth} levels deep; at most {limit} are accepted", field, {"max_depth": limit}
        )


def parse_json(raw: bytes | str, field: str = "body") -> Any:
    """Parse JSON nested at most :data:`MAX_DEPTH` deep; malformed text raises ``invalid_json``.

    NaN and Infinity parse; :func:`non_finite` finds them.
    """
    check_depth(raw, field)
    try:
        return json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ApiError("invalid_json", f"malformed JSON: {exc}", field) from None


def non_finite(value: Any, path: str = "") -> str | None:
    """The path of the first NaN or ±Infinity in a parsed JSON value, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path or "value"
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = ((f"[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for k, v in items:
        sub = f"{path}{k}" if str(k).startswith("[") else (f"{path}.{k}" if path else str(k))
        hit = non_finite(v, sub)
        if hit:
            return hit
    return None


def install_handlers(app: FastAPI) -> None:
    """Register exception handlers so every 4xx body has the error shape."""

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse(exc.to_dict(), status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        err = from_pydantic_errors(list(exc.errors()))
        return JSONResponse(err.to_dict(), status_code=err.status)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        err = api_error(exc)
        return JSONResponse(err.to_dict(), status_code=500)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 405 or (exc.status_code == 404 and route_methods(request.app, request.url.path)):
            return _method_not_allowed(request)  # a 404 there: the page's static mount took a path a route serves
        code = {404: "not_found", 403: "forbidden", 413: "too_large"}.get(exc.status_code, "invalid_message")
        err = ApiError(code, str(exc.detail), None)
        return JSONResponse(err.to_dict(), status_code=exc.status_code, headers=getattr(exc, "headers", None))


def route_methods(app: FastAPI, path: str) -> list[str]:
    """Methods of the routes on ``path``: those spelled exactly so, else those whose template matches it.

    ``/api/runs/import`` is POST only, although ``GET /api/runs/{run_id}`` would take it as a run id (404).
    """
    routes = [rc for rc in iter_route_contexts(app.routes) if rc.methods and rc.path]
    literal = [rc for rc in routes if rc.path == path]
    matching = literal or [rc for rc in routes if compile_path(rc.path)[0].match(path)]
    return sorted({m for rc in matching for m in rc.methods})


def allowed_methods(app: FastAPI, path: str) -> list[str]:
    """Methods allowed on ``path``: its routes', or GET and HEAD for a path no route serves (a static file)."""
    return route_methods(app, path) or ["GET", "HEAD"]


def _method_not_allowed(request: Request) -> JSONResponse:
    """405 with ``Allow`` listing the methods of every route on the path (Starlette lists only the first's)."""
    methods = allowed_methods(request.app, request.url.path)
    err = ApiError(
        "method_not_allowed",
        f"{request.method} is not allowed on {request.url.path}",
        "method",
        {"choices": methods},
    )
    return JSONResponse(err.to_dict(), status_code=405, headers={"Allow": ", ".join(methods)})


MEANING = {
    400: "Malformed JSON, or JSON nested deeper than allowed (invalid_json, too_deep).",
    401: "The server runs with --token and the request carries no valid token (unauthorized).",
    403: "A foreign Origin, or a watch-only client trying to control (forbidden).",
    404: "Unknown session, lane, preset or saved run (not_found).",
    409: "Not allowed in the session's state, or a limit reached (wrong_state, limit).",
    413: "Body larger than the limit (too_large).",
    415: "A body not sent as 'Content-Type: application/json' (unsupported_media_type).",
    421: "A Host header that is not in the allowlist: DNS rebinding guard (host_not_allowed).",
    422: "JSON of the wrong shape, type or range; a path parameter of the wrong type (docs/protocol.md §1).",
    503: "The simulation kernels are still compiling (starting).",
    507: "No room to store it: the run library is full, or the server's disk (library_full, disk_full).",
}
_ERROR_REF = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}


def declared(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """A route's ``responses=``: the error statuses of its own (:func:`declare_errors` adds the common ones)."""
    return {s: {"model": ErrorBody, "description": MEANING[s]} for s in statuses}


TOKEN_GUARDED = ("/api/sessions", "/api/runs", "/api/tune")  # answer 401 without a valid token (with --token)


def _common_statuses(path: str, operation: dict[str, Any]) -> set[int]:
    """Statuses any operation of this shape can answer: the boundary's, the token's and its input validation's."""
    statuses = {403, 421}
    if path.startswith(TOKEN_GUARDED):
        statuses.add(401)
    if "requestBody" in operation:
        statuses |= {400, 413, 415, 422}
    if operation.get("parameters"):
        statuses.add(422)
    return statuses


def declare_errors(app: FastAPI) -> None:
    """Make ``app.openapi()`` list, for every operation, each error status it can answer, with ErrorBody.

    403 and 421 (Host, Origin) on every operation; 401 on the token-guarded ones; 400, 413, 415 and 422 on
    those with a body; 422 on those with parameters (replacing FastAPI's ``HTTPValidationError``, a shape
    this server never sends); the route's own (:func:`declared`).
    """
    base = app.openapi

    def openapi() -> dict[str, Any]:
        schema = base()
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components.setdefault("ErrorBody", ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}"))
        components.pop("HTTPValidationError", None)
        components.pop("ValidationError", None)
        for path, operations in schema.get("paths", {}).items():
            for op in operations.values():
                for status in sorted(_common_statuses(path, op)):
                    op["responses"][str(status)] = {"description": MEANING[status], "content": _ERROR_REF}
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
