"""One error shape for REST and websocket: ``{code, field, message, allowed}`` (docs/protocol.md §1)."""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

STATUS = {
    "invalid_json": 400,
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
    "starting": 503,
    "internal": 500,
}


class ApiError(Exception):
    """A client mistake, reported with a code, the field, a sentence and what is allowed."""

    def __init__(self, code: str, message: str, field: str | None = None, allowed: Any = None) -> None:
        super().__init__(message)
        self.code, self.message, self.field, self.allowed = code, message, field, allowed

    @property
    def status(self) -> int:
        """HTTP status of this error."""
        return STATUS.get(self.code, 400)

    def to_dict(self) -> dict[str, Any]:
        """The wire form."""
        return {"code": self.code, "field": self.field, "message": self.message, "allowed": _plain(self.allowed)}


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


def _loc_to_field(loc: tuple | list, prefix: str | None = None) -> str | None:
    parts: list[str] = []
    for item in loc:
        if item in ("body", "query", "path") and not parts:
            continue
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item:
            parts.append(("." if parts else "") + str(item))
    field = "".join(parts) or None
    if prefix:
        return prefix if field is None else f"{prefix}.{field}"
    return field


def _bounds(ctx: dict[str, Any]) -> dict[str, Any] | None:
    allowed: dict[str, Any] = {}
    for key, name in (("ge", "min"), ("gt", "min"), ("le", "max"), ("lt", "max")):
        if key in ctx:
            allowed[name] = ctx[key]
            if key in ("gt", "lt"):
                allowed["exclusive"] = True
    return allowed or None


def from_pydantic_errors(errors: list[dict[str, Any]], prefix: str | None = None) -> ApiError:
    """Map the first pydantic error to an :class:`ApiError` (all errors are listed in the message)."""
    if not errors:
        return ApiError("invalid_message", "invalid input", prefix)
    first = errors[0]
    kind, ctx = first.get("type", ""), first.get("ctx") or {}
    field = _loc_to_field(first.get("loc", ()), prefix)
    text = "; ".join(f"{_loc_to_field(e.get('loc', ()), prefix) or 'body'}: {e.get('msg')}" for e in errors[:5])
    if kind == "extra_forbidden":
        return ApiError("unknown_field", f"unknown field {field!r}", field)
    if kind in ("json_invalid",):
        return ApiError("invalid_json", f"malformed JSON: {first.get('msg')}", field)
    if kind in ("finite_number",) or (kind == "value_error" and "finite" in str(first.get("msg"))):
        return ApiError("not_finite", f"{field}: the value must be a finite number", field)
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return ApiError("out_of_range", text, field, _bounds(ctx))
    if kind in ("literal_error", "enum"):
        return ApiError("invalid_value", text, field, {"choices": ctx.get("expected")})
    if kind in ("missing", "model_attributes_type", "dict_type", "union_tag_invalid", "union_tag_not_found"):
        return ApiError("invalid_message", text, field)
    return ApiError("invalid_value", text, field)


def from_validation_error(exc: ValidationError, prefix: str | None = None) -> ApiError:
    """Map a pydantic ``ValidationError``."""
    return from_pydantic_errors(exc.errors(include_url=False), prefix)


def parse_json(raw: bytes | str, field: str = "body") -> Any:
    """Parse JSON; malformed text raises ``invalid_json`` (NaN/Infinity parse: see :func:`non_finite`)."""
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
        err = ApiError("internal", f"the server failed: {exc!r}", None)
        return JSONResponse(err.to_dict(), status_code=500)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = {404: "not_found", 405: "invalid_message", 403: "forbidden", 413: "too_large"}.get(
            exc.status_code, "invalid_message"
        )
        err = ApiError(code, str(exc.detail), None)
        return JSONResponse(err.to_dict(), status_code=exc.status_code, headers=getattr(exc, "headers", None))
