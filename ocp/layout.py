"""Where each quantity sits in the decision vector of a collocation NLP.

Pure numpy (no CasADi), so that a problem's size can be checked at the door before the
solver is loaded. Every offset is derived from the ordered list of a block's fields, never
counted by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dynamics import STATE_NAMES

__all__ = ["Layout", "NX", "STATE_NAMES"]

NX = len(STATE_NAMES)
"""States of the pendulum: theta, omega, r."""


@dataclass(frozen=True)
class Layout:
    """Where each quantity sits in the decision vector ``w``.

    ``w = [x_0 (3), block_0, ..., block_{M-1}]`` with ``block_k = [x_k,1..d (3d, the
    collocation states), u_k (1, or u+_k and u-_k with a stroke budget), x_{k+1} (3),
    h_k, t_{k+1}]``:

    - with ``shared_end`` (Radau points, whose last point is the interval's end) x_{k+1}
      *is* the last collocation state and is not stored again: 23 % fewer variables and no
      continuity constraints (but then no continuity multipliers, i.e. no costate
      estimate);
    - with ``timed`` (free segment durations) each block also holds its interval's length
      h_k and the time t_{k+1} of its end node, chained by ``t_{k+1} = t_k + h_k`` and
      ``h_k = h_{k-1}`` inside a segment. A segment's duration is then a chain of local
      variables rather than one variable every interval of the segment depends on, so the
      KKT matrix stays banded (with one duration variable per segment, on the default
      problem's 32 arcs: 36 ms per IPOPT iteration and MUMPS failing to factorise at 800
      sub-intervals).
    """

    intervals: int
    degree: int
    controls: int  # 1: u; 2: u+ and u- (stroke budget)
    shared_end: bool = False
    timed: bool = False

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        """The fields of one block, in order, with their sizes."""
        fields = [("xc", NX * self.degree), ("u_split", self.controls)]
        if not self.shared_end:
            fields.append(("x_end", NX))
        if self.timed:
            fields += [("h", 1), ("t", 1)]
        return tuple(fields)

    @property
    def block_slices(self) -> dict[str, slice]:
        """Each field's rows within a block."""
        names, sizes = zip(*self.fields, strict=True)
        ends = np.cumsum(sizes)
        return {name: slice(int(end - size), int(end))
                for name, size, end in zip(names, sizes, ends, strict=True)}

    @property
    def block(self) -> int:
        """Entries of ``w`` per interval."""
        return sum(size for _, size in self.fields)

    @property
    def size(self) -> int:
        """Length of ``w``."""
        return NX + self.intervals * self.block

    def field_index(self, name: str) -> np.ndarray:
        """Indices in ``w`` of the block field ``name``, shape (field size, M)."""
        rows = np.arange(self.block)[self.block_slices[name]]
        return NX + rows[:, None] + self.block * np.arange(self.intervals)[None, :]

    def state_index(self, name: str) -> np.ndarray:
        """Indices in ``w`` of every stored value of the state ``name`` (collocation and
        end states, x_0 excluded)."""
        values = self.unpack(np.arange(self.size, dtype=float))
        row = STATE_NAMES.index(name)
        stored = [values["xc"][row].ravel()]
        if not self.shared_end:
            stored.append(values["x"][row, 1:])
        return np.sort(np.concatenate(stored)).astype(int)

    def final_index(self, name: str) -> int:
        """Index in ``w`` of the state ``name`` at t = T."""
        return int(self.unpack(np.arange(self.size, dtype=float))["x"][STATE_NAMES.index(name),
                                                                         -1])

    def blocks(self, w):
        """``w`` after x_0 as a (block, M) array (numpy) or matrix (CasADi), one column per
        interval."""
        rest = w[NX:]
        if isinstance(rest, np.ndarray):
            return rest.reshape(self.intervals, self.block).T
        import casadi as ca  # only a symbolic w gets here, so CasADi is loaded already

        return ca.reshape(rest, self.block, self.intervals)

    def split(self, w) -> dict:
        """The fields of every block, and the states at the nodes, from a numeric or
        symbolic ``w``: xc (3d, M), u_split (c, M), x_next (3, M: the end state of each
        interval), and with ``timed`` h (1, M) and t_next (1, M)."""
        blocks, slices = self.blocks(w), self.block_slices
        out = {name: blocks[rows, :] for name, rows in slices.items()}
        last = slice(NX * (self.degree - 1), NX * self.degree)
        out["x_next"] = out["xc"][last, :] if self.shared_end else out.pop("x_end")
        return out

    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Named arrays from a numeric ``w``, in the NLP's units: x (3, M+1), xc (3, d, M),
        u_split (c, M), and with ``timed`` h (M,) and t (M + 1,)."""
        w = np.asarray(w, dtype=float).ravel()
        parts = self.split(w)
        xc = parts["xc"].reshape(self.degree, NX, self.intervals).transpose(1, 0, 2)
        out = {"x": np.hstack([w[:NX, None], parts["x_next"]]), "xc": xc,
               "u_split": parts["u_split"]}
        if self.timed:
            out["h"] = parts["h"][0]
            out["t"] = np.concatenate([[0.0], parts["t"][0]])
        return out

    def pack(self, x: np.ndarray, xc: np.ndarray, u_split: np.ndarray,
             h: np.ndarray | None = None) -> np.ndarray:
        """Inverse of :meth:`unpack`: x (3, M+1), xc (3, d, M), u_split (c, M), and with
        ``timed`` the interval lengths h (M,)."""
        n, d = self.intervals, self.degree
        values = {"xc": xc.transpose(1, 0, 2).reshape(NX * d, n),
                  "u_split": np.reshape(u_split, (self.controls, n)), "x_end": x[:, 1:]}
        if self.timed:
            h = np.asarray(h, float)
            values.update(h=h[None, :], t=np.cumsum(h)[None, :])
        blocks = np.vstack([values[name] for name, _ in self.fields])
        return np.concatenate([x[:, 0], blocks.T.ravel()])


def largest_layout(intervals: int, degree: int) -> Layout:
    """The largest layout of a mesh: end states stored, a stroke budget's two speeds."""
    return Layout(intervals, degree, controls=2)
