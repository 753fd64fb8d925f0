"""Naive O(N) oracle of Algorithm 1 (method.md §5), for tests only.

Every rule is evaluated at every step, in creation order, with the plain formulas of eqs. (10)-(12).
No sorting, no window, no binary search: this is the obvious reading of Algorithm 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class NaiveRule:
    id: int
    centre: float
    width: float
    theta: float = 0.0
    born: int = 0


@dataclass
class NaiveNetwork:
    """One single-input network; ``rules`` are kept in creation order (index == id)."""

    capacity: int = 1024
    rules: list[NaiveRule] = field(default_factory=list)
    # last access: {id: zeta}
    access: dict[int, float] = field(default_factory=dict)

    @staticmethod
    def membership(x: float, c: float, sigma: float) -> float:
        d = (x - c) / sigma
        return math.exp(-d * d)  # eq. (10)

    def output(self, x, Mt, Mt1, offset, width, step):
        """Alg. 1, steps 1-5. Returns (F_hat, status) with status 1 if growth was needed but impossible."""
        mus = [self.membership(x, r.centre, r.width) for r in self.rules]  # step 1
        M_max = max(mus) if mus else 0.0  # step 2
        status = 0
        if M_max < Mt:  # step 3
            if len(self.rules) < self.capacity:
                r = NaiveRule(len(self.rules), x + offset, width, 0.0, step)
                self.rules.append(r)
                mus.append(self.membership(x, r.centre, r.width))
            else:
                status = 1
        fired = {r.id: mu for r, mu in zip(self.rules, mus, strict=True) if mu > Mt1}  # step 4
        # sum in centre order, as the kernel does (only affects the last ulp)
        order = sorted(fired, key=lambda k: self.rules[k].centre)
        total = 0.0
        for k in order:
            total += fired[k]
        self.access = {k: fired[k] / total for k in order}  # step 5, eq. (11)
        F_hat = sum(self.rules[k].theta * z for k, z in self.access.items())
        return F_hat, status

    def adapt(self, s, gamma_dt):
        """Alg. 1, step 6, eq. (12) discretised."""
        for k, z in self.access.items():
            self.rules[k].theta += gamma_dt * s * z

    def snapshot(self):
        rs = sorted(self.rules, key=lambda r: r.centre)
        return {
            "id": [r.id for r in rs],
            "centre": [r.centre for r in rs],
            "width": [r.width for r in rs],
            "theta": [r.theta for r in rs],
            "born": [r.born for r in rs],
        }
