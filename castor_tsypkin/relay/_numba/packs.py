"""The typed packs the kernels of :mod:`castor_tsypkin.relay._numba` take, the codes they
share with :mod:`..filippov`, and the layout of the scratch of one segment.

Encoding
--------
The relay loop is a table (:mod:`..switching`): mode ``mi`` (an index into every
per-mode array) has the affine field of :class:`ModePack`, the guards of
:class:`GuardPack` with, per guard row, the mode that follows it and the sliding mode
entered instead where the fields point against each other there (-1: none), and in
:class:`LoopPack` its public code (``codes``; the inverse table ``index_of[code + 3]``)
and, for a sliding mode, the interval of ``C A x`` where sliding holds and the level of
its surface.
guard kinds: 0 section, 1 diverged, 2 relay, 3 exit (to the level above the surface),
4 exit (to the level below).
end codes: the index in ``END_KINDS`` (0 switch, 1 enter_sliding, 2 exit_sliding,
3 section, 4 end, 5 diverged, 6 zeno); -1 means "mode inconsistent with the state" (the
caller raises a ``ValueError`` naming the guard).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jit import _inline

__all__ = ["ModePack", "GuardPack", "LoopPack", "RootFlow", "FollowPack", "END_SWITCH",
           "END_ENTER", "END_EXIT", "END_SECTION", "END_END", "END_DIVERGED", "END_ZENO",
           "END_INCONSISTENT", "CODE_OFFSET", "kernel_packs"]

#: ``index_of[code + CODE_OFFSET]``: mode codes run from -3 to 3
CODE_OFFSET = 3


class ModePack(NamedTuple):
    """The data of the modes, stacked by mode index (``FilippovFlow``)."""
    stacks: np.ndarray          # (m, K + 1, n + 1, n + 1) step maps Phi(j dt)
    taylors: np.ndarray         # (m, tmax, n + 1, n + 1) Taylor terms of aug dt
    ntay: np.ndarray            # (m,) int64: how many of them (0: none)
    augs: np.ndarray            # (m, n + 1, n + 1) augmented matrices [[M, b], [0, 0]]
    Ms: np.ndarray              # (m, n, n)
    bs: np.ndarray              # (m, n)
    dt: float                   # grid step [s]
    K: int                      # grid steps per block


class GuardPack(NamedTuple):
    """The affine guards ``G x + k`` of every mode, stacked by mode (at most 6 rows;
    ``FilippovFlow``), in five arrays (every array a kernel takes costs an atomic
    reference-count pair per call, and the dispatch of a call types each one):

    * ``G2`` ``(m, 2, 6, n)``: the rows ``G`` and their derivatives along the field
      ``G M``;
    * ``F3`` ``(m, 3, 6)``: the constants ``k``, their derivatives ``G b`` and the row
      1-norms;
    * ``I4`` ``(m, 4, 6)`` int64: the kind codes, the priorities, the mode index after
      each row's event and the sliding mode entered instead (-1: none);
    * ``B2`` ``(m, 2, 6)`` bool: must-stay-positive flags, section flags;
    * ``ngs`` ``(m,)`` int64: the number of rows of each mode."""
    G2: np.ndarray
    F3: np.ndarray
    I4: np.ndarray
    B2: np.ndarray
    ngs: np.ndarray


class RootFlow(NamedTuple):
    """What the root finder of one guard in one step needs (``events._root``): the exact
    flow of the mode over the step from ``xa`` and the guard ``c x + kc``."""
    stack: np.ndarray           # (K + 1, n + 1, n + 1) step maps of the mode
    aug: np.ndarray             # (n + 1, n + 1) its augmented matrix
    M: np.ndarray               # (n, n)
    bvec: np.ndarray            # (n,)
    dt: float                   # grid step [s]
    xa: np.ndarray              # (n + 1,) augmented state at the start of the step
    h: float                    # the step [s]
    c: np.ndarray               # (n,) guard row
    kc: float                   # guard constant
    n: int                      # states


class LoopPack(NamedTuple):
    """The constants of the relay loop the event loop needs."""
    V3: np.ndarray              # (3, n): C A (the sliding condition, exit guards), C, B
    CB: float                   # C B (1 where it is 0: never divided by then)
    max_switches: int           # the Zeno guard: events ...
    zeno_window: float          # ... within this window [s]
    codes: np.ndarray           # (m,) int64: the public code of each mode
    index_of: np.ndarray        # (7,) int64: the mode index of code c at c + CODE_OFFSET
    S3: np.ndarray              # (3, m): a sliding mode holds while S3[0] < C A x <
    #                             S3[1] (entry test); S3[2] the level c of its surface
    is_slide: np.ndarray        # (m,) bool: a sliding mode


class FollowPack(NamedTuple):
    """The settings of one call of the follow loop (``maps._follow_steps``)."""
    limit_from_x: bool          # the divergence rows of the guards follow the state
    scale: float                # the orbit size the moves are measured in
    newton_below: float         # a move below this (of the scale) asks for a Newton try
    need_marks: bool            # the known orbits are not yet placed on the section
    marks_x: np.ndarray         # (m, n) where they cross the section ...
    marks_mode: np.ndarray      # (m,) int64: ... and in which relay mode


def kernel_packs(mode_pack, guard_pack, loop_pack):
    """The three packs as *plain tuples* ``(mode_data, guard_data, loop_data)``, with
    the scalar types the kernels are compiled for (one specialisation), for the kernels
    Python calls (:func:`.events._advance`, :func:`.maps._newton_orbit`,
    :func:`.maps._follow_steps`), which name them with :func:`_named`.

    Why not the named tuples themselves: numba types a named tuple argument in Python,
    a plain one in C, 4.0 against 1.8 us a call, and a predict makes hundreds of calls.
    ``benchmarks/run.py --against`` the named version: "predict case 5 with orbits and
    the census" (what ``castor-tsypkin predict --case 5`` runs) 20.9 -> 18.9 ms (0.90),
    "predict case 5 with sliding orbits" 3.94 -> 3.68 ms (0.93)."""
    stacks, taylors, ntay, augs, Ms, bs, dt, K = mode_pack
    V3, CB, ms, zw, codes, index_of, S3, isl = loop_pack
    return ((stacks, taylors, ntay, augs, Ms, bs, float(dt), int(K)),
            tuple(guard_pack),
            (V3, float(CB), int(ms), float(zw), codes, index_of, S3, isl))


@_inline
def _named(mode_data, guard_data, loop_data):
    """The packs of the plain tuples of :func:`kernel_packs`: ``(ModePack, GuardPack,
    LoopPack)``."""
    return ModePack(*mode_data), GuardPack(*guard_data), LoopPack(*loop_data)


END_SWITCH, END_ENTER, END_EXIT, END_SECTION, END_END, END_DIVERGED, END_ZENO = range(7)
END_INCONSISTENT = -1

# Flags and small integers passed between kernels as typed scalars, not literals: numba
# compiles a separate specialisation of the callee for every literal argument (a second
# _advance for the constant "no event limit", a second _root and _newton for the
# constant flags: ~8 s of the first compile), with the same machine arithmetic.
_TRUE = np.bool_(True)
_FALSE = np.bool_(False)
_ROW0 = np.int64(0)
_ROW1 = np.int64(1)
_NO_CAP = np.int64(-1)


#: rows of the stacked scratch of :func:`_segment` (see :func:`_work`); module constants
#: are compile-time constants to numba, so ``gf[_GF_G0, i]`` costs what ``gf[1, i]`` does
_GF_SCALE, _GF_G0, _GF_ST_TAU, _GF_ST_G, _GF_ST_D, _GF_FR_T, _GF_ABS_GD = range(7)
_GB_ST_HAS, _GB_ON, _GB_FR_OK = range(3)
_GX_ST, _GX_FR = range(2)
_V1_XA, _V1_XS, _V1_ROOT = range(3)
_VV_FIRST, _VV_LOCAL, _VV_EVENT = range(3)
_TG_TAU, _TG_XMAX = range(2)
_GD_G, _GD_D = range(2)


@_inline
def _work(n, K, ngmax):
    """Scratch arrays of :func:`_segment`, allocated once per ``advance`` call, stacked
    by shape: ``gf`` the per-guard floats (rows: scale, g at the start, shifted start
    time, g and g' there, root time, |Gd|_1), ``gb`` the per-guard flags (shifted start
    found, still on the surface, root found), ``gx`` the per-guard states (shifted
    start, root), ``v1`` the augmented states (block start, shifted start, root), ``VV``
    Taylor terms (first step, local state, event step), ``Xg`` the grid states, ``tg``
    the grid times and max|x|, ``GD`` the grid values of g and g', ``d_known`` which g'
    are formed, ``cw`` the coefficients of a root's polynomial."""
    n1 = n + 1
    return (np.zeros((7, ngmax)), np.zeros((3, ngmax), dtype=np.bool_),
            np.zeros((2, ngmax, n1)), np.zeros((3, n1)), np.zeros((3, 60, n1)),
            np.zeros((K + 2, n1)), np.zeros((2, K + 2)), np.zeros((2, K + 2, ngmax)),
            np.zeros((K + 2, ngmax), dtype=np.bool_), np.zeros((2, 60)))


#: grid points of a block whose states and guards are formed at a time: the scan for
#: an event stops at the first step that has one, so the rest of a 32-step block (half
