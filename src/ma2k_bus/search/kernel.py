"""The compiled search kernel (numba): the hot path of the search, in one implementation.

Everything that runs per node lives here: the collision model's clearance and the exact
motion certification, the production rules, the repeat index, OPEN, pointer redirection
and revision of descendants, the termination test, and in the bidirectional searcher the
nearest-opposite index and OPEN's re-evaluation on every batch. The Python modules
(:mod:`~ma2k_bus.search.astar`, :mod:`~ma2k_bus.search.bidirectional`,
:mod:`~ma2k_bus.world.collision`) hold the state in numpy arrays, grow them, and call in;
docs/SEARCH.md describes the design. This module is imported only by code that searches
or checks collisions (``import numba`` costs a third of a second).

**The collision model as data.** A model is the tuple ``(kind, params, boxes)``: an int,
a float64 vector and a float64 (k, 6) array of boxes (lo, hi; ±inf allowed).
:func:`clearance` dispatches on the kind; :func:`certify` (clearance balls and bisection
with an explicit stack) is the same for every kind. ``params[0]`` is, for every kind, the
smallest piece certification bisects to. Adding a kind is a new constant, a new branch in
:func:`clearance` and its parameter layout.

**A tree** is the tuple ``(I, S, F, C, P, R, G, HK, HV, BP, H)``: per node int32 columns ``I``
(coordinates, parent, depth, first child, next sibling, and the heap: slot i of OPEN's
binary heap in column HEAP, a node's slot in column HPOS), status bytes ``S``, float64
columns ``F`` (h, clearance; and heap slot i's key), int64 counters ``C``, float64 parameters ``P``, the fixed
triad's rules ``R`` and the repeat index (blocks of cells in the pool ``BP``, found through
a dense table ``G`` or an open-addressing hash ``HK``/``HV``) and the guide grid's route
lengths ``H`` (:func:`guide_field`; one unused slot with the straight distance). OPEN is
ordered by (f, h, id). The arrays are preallocated and grown by the caller (doubling); a
compiled loop that might run out of room returns :data:`NEED_ROOM` before it starts an
expansion, and resumes where it stopped when called again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import cgutils
from numba.extending import intrinsic

from ma2k_bus.search.kernel_layout import *  # noqa: F403  (the layout's names are the kernel's)

#: The first 16 hex digits of kernel_layout.py's SHA-256. numba compiles the layout's
#: constants into the code and judges its cache fresh by this file's text alone, so a
#: change of the layout must change this file: this line (tests/unit/test_kernel_stamp.py
#: checks it). Otherwise the cache would keep the old constants.
LAYOUT_SHA256 = "78fab3fe7260e818"

_RAD_TO_DEG = 180.0 / math.pi


@intrinsic
def _borrow(typingctx, arr):  # type: ignore[no-untyped-def]
    """The same array without its reference count (a view that owns nothing). numba counts
    references to every array a function takes, atomically; the loops below borrow their
    arrays once, for the duration of the call that holds them, so that the many small
    functions they call count nothing.

    Borrow only what the caller owns (a parameter, or an array inside a parameter): numba
    frees a variable after its last use, so an array the function made itself is freed
    right after ``_borrow(a)`` when nothing uses ``a`` later, and the view points into
    freed memory. (The loops once borrowed their own scratch arrays this way: their writes
    went into memory that the next allocation had been given, and now and then malloc found
    its heap corrupted and aborted the process.) Scratch room a loop makes for itself is
    passed on as it is (:func:`_scratch`)."""
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        out.nitems, out.itemsize, out.data = ary.nitems, ary.itemsize, ary.data
        out.shape, out.strides = ary.shape, ary.strides
        return out._getvalue()
    return arr(arr), codegen


@njit(cache=True)
def _scratch():
    """A loop's own scratch room: the successors' work (6, 10), their clearances (6) and a
    certification stack (64, 9). Owned arrays, never borrowed (see :func:`_borrow`)."""
    return np.empty((6, 10), dtype=np.int64), np.empty(6), np.empty((64, 9))


# --- the collision model ----------------------------------------------------------------

@njit(cache=True)
def wrist_point(params, q0, q1, q2):
    """The wrist centre (mm) of a configuration in reference units."""
    t1 = params[WP_LO] + q0 * params[WP_SCALE] + params[WP_OFFSET]
    t2 = params[WP_LO + 1] + q1 * params[WP_SCALE + 1] + params[WP_OFFSET + 1]
    if params[WP_PLANAR] != 0.0:
        a2, a3, d1 = params[WP_A + 1], params[WP_A + 2], params[WP_D]
        t23 = t2 + (params[WP_LO + 2] + q2 * params[WP_SCALE + 2]) + params[WP_OFFSET + 2]
        r = a2 * math.cos(t2) + a3 * math.cos(t23)
        return r * math.cos(t1), r * math.sin(t1), d1 + a2 * math.sin(t2) + a3 * math.sin(t23), r
    # the general DH chain of the first three rows: frame-3 origin carried back to the base
    t3 = params[WP_LO + 2] + q2 * params[WP_SCALE + 2] + params[WP_OFFSET + 2]
    a3 = params[WP_A + 2]
    px, py, pz = a3 * math.cos(t3), a3 * math.sin(t3), params[WP_D + 2]
    for row, theta in ((1, t2), (0, t1)):
        ct, st = math.cos(theta), math.sin(theta)
        al = params[WP_ALPHA + row]
        ca, sa = math.cos(al), math.sin(al)
        a, d = params[WP_A + row], params[WP_D + row]
        px, py, pz = (ct * px - st * ca * py + st * sa * pz + a * ct,
                      st * px + ct * ca * py - ct * sa * pz + a * st,
                      sa * py + ca * pz + d)
    return px, py, pz, 0.0


@njit(cache=True)
def _wrist_clearance(params, boxes, q0, q1, q2):
    px, py, pz, r = wrist_point(params, q0, q1, q2)
    best = pz - params[WP_FLOOR]
    if best < 0:
        return -1.0
    for b in range(boxes.shape[0]):
        sq = 0.0
        for k, c in ((0, px), (1, py), (2, pz)):
            lo, hi = boxes[b, k], boxes[b, 3 + k]
            if c < lo:
                sq += (lo - c) * (lo - c)
            elif c > hi:
                sq += (c - hi) * (c - hi)
        if sq <= 0.0:
            return -1.0
        if sq < best * best:
            best = math.sqrt(sq)
    if params[WP_PLANAR] == 0.0:
        return best / params[WP_MM_PER_UNIT]
    # the local Lipschitz bound (docs/SEARCH.md): rho (b + grow rho) <= distance
    b = abs(r) * params[WP_RPU1] + math.hypot(r, pz - params[WP_D]) * params[WP_RPU2] + params[WP_LEVER3]
    return 2.0 * best / (b + math.sqrt(b * b + 4.0 * params[WP_GROW] * best))


@njit(cache=True)
def _cspace_clearance(boxes, q0, q1, q2):
    if boxes.shape[0] == 0:
        return FAR
    best = np.inf
    for b in range(boxes.shape[0]):
        outside = 0.0
        inside = -np.inf
        for k, c in ((0, q0), (1, q1), (2, q2)):
            gap = max(boxes[b, k] - c, c - boxes[b, 3 + k])
            if gap > outside:
                outside = gap
            if gap > inside:
                inside = gap
        d = outside if outside > 0 else inside
        if d < best:
            best = d
    return best - HAIR


# --- the whole arm ------------------------------------------------------------------------
#
# Links are capsules: a segment and a radius. A box is grown by the radius and the padding:
# a link collides with it when the segment comes nearer than radius + padding; the floor,
# when the segment's lower end does. docs/SCENARIOS.md "The whole-arm model".

@njit(cache=True)
def _point_box_sq(boxes, b, x, y, z):
    """Squared distance from a point to box b (closed; bounds may be infinite)."""
    sq = 0.0
    for k, c in ((0, x), (1, y), (2, z)):
        lo, hi = boxes[b, k], boxes[b, 3 + k]
        if c < lo:
            sq += (lo - c) * (lo - c)
        elif c > hi:
            sq += (c - hi) * (c - hi)
    return sq


@njit(cache=True)
def _seg_slope(boxes, b, ax, ay, az, dx, dy, dz, t):
    """Half the derivative in t of the squared distance from a + t·d to box b."""
    s = 0.0
    for k, c, dk in ((0, ax + t * dx, dx), (1, ay + t * dy, dy), (2, az + t * dz, dz)):
        lo, hi = boxes[b, k], boxes[b, 3 + k]
        if c < lo:
            s += dk * (c - lo)
        elif c > hi:
            s += dk * (c - hi)
    return s


@njit(cache=True)
def seg_box_sq(boxes, b, ax, ay, az, bx, by, bz):
    """Squared distance from the segment a → b to box b, exactly: the squared distance of
    a + t·(b − a) is convex and quadratic between the t where a coordinate crosses a face
    plane, so its slope is monotone and linear between those breakpoints; the least is
    where the slope crosses zero."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    t_lo, t_hi = 0.0, 1.0
    s_lo = _seg_slope(boxes, b, ax, ay, az, dx, dy, dz, 0.0)
    if s_lo >= 0.0:
        return _point_box_sq(boxes, b, ax, ay, az)
    s_hi = _seg_slope(boxes, b, ax, ay, az, dx, dy, dz, 1.0)
    if s_hi <= 0.0:
        return _point_box_sq(boxes, b, bx, by, bz)
    for k, c, dk in ((0, ax, dx), (1, ay, dy), (2, az, dz)):
        if dk == 0.0:
            continue
        for bound in (boxes[b, k], boxes[b, 3 + k]):
            t = (bound - c) / dk
            if t_lo < t < t_hi:
                st = _seg_slope(boxes, b, ax, ay, az, dx, dy, dz, t)
                if st <= 0.0:
                    t_lo, s_lo = t, st
                else:
                    t_hi, s_hi = t, st
    t = t_lo - s_lo * (t_hi - t_lo) / (s_hi - s_lo)
    return _point_box_sq(boxes, b, ax + t * dx, ay + t * dy, az + t * dz)


@njit(cache=True)
def _free_radius(dist, b, grow):
    """The local Lipschitz bound's free radius (docs/SEARCH.md): rho (b + grow rho) <= dist."""
    return 2.0 * dist / (b + math.sqrt(b * b + 4.0 * grow * dist))


@njit(cache=True)
def _capsule_gap(params, boxes, ax, ay, az, bx, by, bz, radius, best):
    """min(best, the gap in mm between the capsule a → b of ``radius`` and the padded boxes
    and floor); -1 as soon as it is not positive (boxes) or negative (floor)."""
    reach = radius + params[WA_PAD]
    point = ax == bx and ay == by and az == bz
    g = min(az, bz) - params[WP_FLOOR] - reach
    if g < 0.0:
        return -1.0
    if g < best:
        best = g
    for b in range(boxes.shape[0]):
        # the segment's bounding box's distance to the box bounds the segment's from below:
        # when even that is past what could lower ``best`` the exact distance is not needed
        lim = best + reach
        lb = 0.0
        for k, lo_s, hi_s in ((0, min(ax, bx), max(ax, bx)), (1, min(ay, by), max(ay, by)),
                              (2, min(az, bz), max(az, bz))):
            lo, hi = boxes[b, k], boxes[b, 3 + k]
            if hi_s < lo:
                lb += (lo - hi_s) * (lo - hi_s)
            elif lo_s > hi:
                lb += (lo_s - hi) * (lo_s - hi)
        if lb >= lim * lim:
            continue
        # a ball (a = b): the box's distance is that lower bound itself, to the last bit
        sq = lb if point else seg_box_sq(boxes, b, ax, ay, az, bx, by, bz)
        if sq <= reach * reach:
            return -1.0
        if sq < lim * lim:
            best = math.sqrt(sq) - reach
    return best


@njit(cache=True)
def _whole_arm_clearance(params, boxes, q0, q1, q2):
    """The search's whole-arm clearance (units): upper arm and forearm as capsules, the hand
    as the ball about the wrist centre that holds it in any wrist pose."""
    t1 = params[WP_LO] + q0 * params[WP_SCALE] + params[WP_OFFSET]
    t2 = params[WP_LO + 1] + q1 * params[WP_SCALE + 1] + params[WP_OFFSET + 1]
    t23 = t2 + (params[WP_LO + 2] + q2 * params[WP_SCALE + 2]) + params[WP_OFFSET + 2]
    a2, a3, d1 = params[WP_A + 1], params[WP_A + 2], params[WP_D]
    c1, s1 = math.cos(t1), math.sin(t1)
    re = a2 * math.cos(t2)
    ez = d1 + a2 * math.sin(t2)
    r = re + a3 * math.cos(t23)
    wz = ez + a3 * math.sin(t23)
    ex, ey, wx, wy = re * c1, re * s1, r * c1, r * s1
    du = _capsule_gap(params, boxes, 0.0, 0.0, d1, ex, ey, ez, params[WA_R_UPPER], np.inf)
    if du < 0.0:
        return -1.0
    df = _capsule_gap(params, boxes, ex, ey, ez, wx, wy, wz, params[WA_R_FORE], np.inf)
    if df < 0.0:
        return -1.0
    dh = _capsule_gap(params, boxes, wx, wy, wz, wx, wy, wz, params[WA_HAND_BALL], np.inf)
    if dh < 0.0:
        return -1.0
    rpu1, rpu2, lever3, grow = params[WP_RPU1], params[WP_RPU2], params[WP_LEVER3], params[WP_GROW]
    ds = math.hypot(r, wz - d1)     # the wrist centre's distance from the shoulder
    ru = _free_radius(du, abs(re) * rpu1 + abs(a2) * rpu2, grow)
    rf = _free_radius(df, max(abs(re), abs(r)) * rpu1 + max(abs(a2), ds) * rpu2 + lever3, grow)
    rh = _free_radius(dh, abs(r) * rpu1 + ds * rpu2 + lever3, grow)
    return min(ru, min(rf, rh))


@njit(cache=True)
def arm_chain(params, q, out):
    """The whole-arm model's points of a six-joint configuration q (units) into ``out``
    (7, 3), mm: frames 1, 2, 3 (shoulder, elbow, wrist centre), 4, 5, 6 and the tool point.
    The upper arm is points 0-1, the forearm 1-2, the hand 2-3-4-5-6."""
    m = np.eye(4)
    for i in range(6):
        if i < 3:
            theta = params[WP_LO + i] + q[i] * params[WP_SCALE + i] + params[WP_OFFSET + i]
            d, a, al = params[WP_D + i], params[WP_A + i], params[WP_ALPHA + i]
        else:
            j = i - 3
            theta = params[WA_LO6 + j] + q[i] * params[WA_SCALE6 + j] + params[WA_OFFSET6 + j]
            d, a, al = params[WA_D6 + j], params[WA_A6 + j], params[WA_ALPHA6 + j]
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa = math.cos(al), math.sin(al)
        # m = m · A_i, A_i = [[ct, -st ca, st sa, a ct], [st, ct ca, -ct sa, a st], [0, sa, ca, d]]
        for row in range(3):
            m0, m1, m2, m3 = m[row, 0], m[row, 1], m[row, 2], m[row, 3]
            m[row, 0] = m0 * ct + m1 * st
            m[row, 1] = -m0 * st * ca + m1 * ct * ca + m2 * sa
            m[row, 2] = m0 * st * sa - m1 * ct * sa + m2 * ca
            m[row, 3] = m0 * a * ct + m1 * a * st + m2 * d + m3
        out[i, 0], out[i, 1], out[i, 2] = m[0, 3], m[1, 3], m[2, 3]
    tool = params[WA_TOOL]
    out[6, 0] = out[5, 0] + tool * m[0, 2]
    out[6, 1] = out[5, 1] + tool * m[1, 2]
    out[6, 2] = out[5, 2] + tool * m[2, 2]


@njit(cache=True)
def _link_gaps(params, boxes, pts):
    """The gap (mm) of the upper arm, the forearm and the hand (exact) at the points of
    :func:`arm_chain`; each -1 when that link collides."""
    du = _capsule_gap(params, boxes, pts[0, 0], pts[0, 1], pts[0, 2], pts[1, 0], pts[1, 1], pts[1, 2],
                      params[WA_R_UPPER], np.inf)
    df = _capsule_gap(params, boxes, pts[1, 0], pts[1, 1], pts[1, 2], pts[2, 0], pts[2, 1], pts[2, 2],
                      params[WA_R_FORE], np.inf)
    dh = np.inf
    for k in range(2, 6):
        dh = _capsule_gap(params, boxes, pts[k, 0], pts[k, 1], pts[k, 2], pts[k + 1, 0], pts[k + 1, 1],
                          pts[k + 1, 2], params[WA_R_HAND], dh)
        if dh < 0.0:
            break
    return du, df, dh


@njit(cache=True)
def clearance6(params, boxes, q, pts):
    """The exact whole-arm clearance (units, Chebyshev over all six joints) of a six-joint
    configuration: each link's gap over the most its points move per unit."""
    arm_chain(params, q, pts)
    du, df, dh = _link_gaps(params, boxes, pts)
    if du < 0.0 or df < 0.0 or dh < 0.0:
        return -1.0
    return min(du / params[WA_L_UPPER], min(df / params[WA_L_FORE], dh / params[WA_L_HAND]))


@njit(cache=True)
def certify6(params, boxes, a, b, stack, pts):
    """Whether the straight six-joint motion a → b is free under the exact whole-arm model:
    :func:`certify`'s balls and bisection in six dimensions, down to ``params[0]`` units.
    ``stack`` is (k, 15) room: a piece's ends, their clearances and its length."""
    ca = clearance6(params, boxes, a, pts)
    cb = clearance6(params, boxes, b, pts)
    if ca < 0 or cb < 0:
        return False
    size = 0.0
    for i in range(6):
        size = max(size, abs(b[i] - a[i]))
    if ca + cb > size:
        return True
    min_piece = params[0]
    q = np.empty(6)
    lo = np.empty(6)
    hi = np.empty(6)
    for i in range(6):
        stack[0, i], stack[0, 6 + i] = a[i], b[i]
    stack[0, 12], stack[0, 13], stack[0, 14] = ca, cb, size
    top = 1
    while top > 0:
        top -= 1
        for i in range(6):
            lo[i], hi[i] = stack[top, i], stack[top, 6 + i]
            q[i] = 0.5 * (lo[i] + hi[i])
        c_lo, c_hi, size = stack[top, 12], stack[top, 13], stack[top, 14]
        c = clearance6(params, boxes, q, pts)
        half = 0.5 * size
        if c < 0 or half < min_piece:
            return False
        if top + 2 > stack.shape[0]:
            grown = np.empty((2 * stack.shape[0], 15))
            grown[:top] = stack[:top]
            stack = grown
        if c + c_hi <= half:
            for i in range(6):
                stack[top, i], stack[top, 6 + i] = q[i], hi[i]
            stack[top, 12], stack[top, 13], stack[top, 14] = c, c_hi, half
            top += 1
        if c_lo + c <= half:
            for i in range(6):
                stack[top, i], stack[top, 6 + i] = lo[i], q[i]
            stack[top, 12], stack[top, 13], stack[top, 14] = c_lo, c, half
            top += 1
    return True


@njit(cache=True)
def certify6_many(params, boxes, a, b):
    """:func:`certify6` of six-joint motions a[i] → b[i] ((N, 6) each)."""
    out = np.empty(a.shape[0], dtype=np.bool_)
    stack = np.empty((64, 15))
    pts = np.empty((7, 3))
    for i in range(a.shape[0]):
        out[i] = certify6(params, boxes, a[i], b[i], stack, pts)
    return out


@njit(cache=True)
def clearances6(params, boxes, q):
    """:func:`clearance6` of configurations (N, 6)."""
    out = np.empty(q.shape[0])
    pts = np.empty((7, 3))
    for i in range(q.shape[0]):
        out[i] = clearance6(params, boxes, q[i], pts)
    return out


@njit(cache=True)
def _capsule_hit(params, boxes, pts, k, radius):
    """What the capsule pts[k] → pts[k + 1] of ``radius`` reaches into: a box's index, -1
    for the floor, -2 for nothing."""
    ax, ay, az, bx, by, bz = pts[k, 0], pts[k, 1], pts[k, 2], pts[k + 1, 0], pts[k + 1, 1], pts[k + 1, 2]
    reach = radius + params[WA_PAD]
    for b in range(boxes.shape[0]):
        if seg_box_sq(boxes, b, ax, ay, az, bx, by, bz) <= reach * reach:
            return b
    if min(az, bz) - params[WP_FLOOR] - reach < 0.0:
        return -1
    return -2


@njit(cache=True)
def offender6(params, boxes, q, ball):
    """The first link of a six-joint configuration that collides and what it is in:
    (LINK_UPPER | LINK_FORE | LINK_HAND, box index or -1 for the floor), or (LINK_NONE, -2).
    With ``ball`` the hand is the search's ball about the wrist centre, else its capsules."""
    pts = np.empty((7, 3))
    arm_chain(params, q, pts)
    hit = _capsule_hit(params, boxes, pts, 0, params[WA_R_UPPER])
    if hit != -2:
        return LINK_UPPER, hit
    hit = _capsule_hit(params, boxes, pts, 1, params[WA_R_FORE])
    if hit != -2:
        return LINK_FORE, hit
    if ball:
        pts[3, 0], pts[3, 1], pts[3, 2] = pts[2, 0], pts[2, 1], pts[2, 2]
        hit = _capsule_hit(params, boxes, pts, 2, params[WA_HAND_BALL])
        if hit != -2:
            return LINK_HAND, hit
        return LINK_NONE, -2
    for k in range(2, 6):
        hit = _capsule_hit(params, boxes, pts, k, params[WA_R_HAND])
        if hit != -2:
            return LINK_HAND, hit
    return LINK_NONE, -2


@njit(cache=True)
def arm_chains(params, q):
    """:func:`arm_chain` of configurations (N, 6): points (N, 7, 3) mm."""
    out = np.empty((q.shape[0], 7, 3))
    for i in range(q.shape[0]):
        arm_chain(params, q[i], out[i])
    return out


@njit(cache=True)
def clearance(kind, params, boxes, q0, q1, q2):
    """A Chebyshev radius (units) around configuration q inside which every configuration
    is free; < 0 where q itself collides."""
    if kind == WRIST_CENTRE:
        return _wrist_clearance(params, boxes, q0, q1, q2)
    if kind == WHOLE_ARM:
        return _whole_arm_clearance(params, boxes, q0, q1, q2)
    return _cspace_clearance(boxes, q0, q1, q2)


@njit(cache=True)
def certify(kind, params, boxes, a0, a1, a2, b0, b1, b2, ca, cb, stack):
    """Whether the straight motion a → b is free (ends included): the free balls of points
    along it must cover it. ``ca``/``cb`` are the ends' clearances, NaN where unknown.
    Uncovered pieces are bisected (an explicit stack) down to ``params[0]`` units; a piece
    still uncovered then is taken as colliding."""
    if ca != ca:
        ca = clearance(kind, params, boxes, a0, a1, a2)
    if cb != cb:
        cb = clearance(kind, params, boxes, b0, b1, b2)
    if ca < 0 or cb < 0:
        return False
    size = max(abs(b0 - a0), abs(b1 - a1), abs(b2 - a2))
    if ca + cb > size:
        return True
    min_piece = params[0]  # ``stack``: (k, 9) room, grown here when a motion needs more
    top = 0
    stack[0, 0], stack[0, 1], stack[0, 2] = a0, a1, a2
    stack[0, 3], stack[0, 4], stack[0, 5] = b0, b1, b2
    stack[0, 6], stack[0, 7], stack[0, 8] = ca, cb, size
    top = 1
    while top > 0:
        top -= 1
        l0, l1, l2 = stack[top, 0], stack[top, 1], stack[top, 2]
        h0, h1, h2 = stack[top, 3], stack[top, 4], stack[top, 5]
        c_lo, c_hi, size = stack[top, 6], stack[top, 7], stack[top, 8]
        m0, m1, m2 = 0.5 * (l0 + h0), 0.5 * (l1 + h1), 0.5 * (l2 + h2)
        c = clearance(kind, params, boxes, m0, m1, m2)
        half = 0.5 * size
        if c < 0 or half < min_piece:
            return False
        if top + 2 > stack.shape[0]:
            grown = np.empty((2 * stack.shape[0], 9))
            grown[:top] = stack[:top]
            stack = grown
        if c + c_hi <= half:
            stack[top, 0], stack[top, 1], stack[top, 2] = m0, m1, m2
            stack[top, 3], stack[top, 4], stack[top, 5] = h0, h1, h2
            stack[top, 6], stack[top, 7], stack[top, 8] = c, c_hi, half
            top += 1
        if c_lo + c <= half:
            stack[top, 0], stack[top, 1], stack[top, 2] = l0, l1, l2
            stack[top, 3], stack[top, 4], stack[top, 5] = m0, m1, m2
            stack[top, 6], stack[top, 7], stack[top, 8] = c_lo, c, half
            top += 1
    return True


@njit(cache=True)
def clearances(kind, params, boxes, q):
    """:func:`clearance` of configurations (N, 3)."""
    out = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        out[i] = clearance(kind, params, boxes, q[i, 0], q[i, 1], q[i, 2])
    return out


@njit(cache=True)
def certify_many(kind, params, boxes, a, b, ca, cb):
    """:func:`certify` of motions a[i] → b[i] ((N, 3) each; clearances (N,), NaN unknown)."""
    out = np.empty(a.shape[0], dtype=np.bool_)
    stack = np.empty((64, 9))
    for i in range(a.shape[0]):
        out[i] = certify(kind, params, boxes, a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2],
                         ca[i], cb[i], stack)
    return out


@njit(cache=True)
def wrist_points(params, q):
    """Wrist centres (N, 3) mm of configurations (N, 3) in reference units."""
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        x, y, z, _ = wrist_point(params, q[i, 0], q[i, 1], q[i, 2])
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
    return out


# --- arcs ---------------------------------------------------------------------------------

@njit(cache=True)
def arc_point(a0, a1, a2, b0, b1, b2, i, n):
    """Point i of n (1..n) on the arc a → b, rounded half up (n: the arc is b)."""
    if i == n:
        return b0, b1, b2
    return (math.floor(a0 + (b0 - a0) * i / n + 0.5), math.floor(a1 + (b1 - a1) * i / n + 0.5),
            math.floor(a2 + (b2 - a2) * i / n + 0.5))


@njit(cache=True)
def arc_free(kind, params, boxes, a0, a1, a2, b0, b1, b2, ca, cb, step, stack):
    """Whether the motion a → b (integer points) is free as the micro-steps make it:
    straight when covered by the ends' balls or one step long, else through the rounded
    points of ``ceil(Chebyshev / step)`` equal parts."""
    d = max(abs(b0 - a0), abs(b1 - a1), abs(b2 - a2))
    if ca + cb > d:
        return True
    n = max(1, -(-d // step))
    p0, p1, p2 = a0, a1, a2
    c_prev = ca
    for i in range(1, n + 1):
        q0, q1, q2 = arc_point(a0, a1, a2, b0, b1, b2, i, n)
        # a point's clearance is worked out once, for the motion it ends and the one it begins
        c_next = cb if i == n else clearance(kind, params, boxes, float(q0), float(q1), float(q2))
        if not certify(kind, params, boxes, float(p0), float(p1), float(p2), float(q0), float(q1),
                       float(q2), c_prev, c_next, stack):
            return False
        p0, p1, p2 = q0, q1, q2
        c_prev = c_next
    return True


@njit(cache=True)
def arc_free_many(kind, params, boxes, a, b, step):
    """:func:`arc_free` of integer arcs a[i] → b[i], nothing known of the ends."""
    out = np.empty(a.shape[0], dtype=np.bool_)
    stack = np.empty((64, 9))
    for i in range(a.shape[0]):
        out[i] = arc_free(kind, params, boxes, a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2],
                          np.nan, np.nan, step, stack)
    return out


@njit(cache=True)
def farthest_pass(kind, params, boxes, pts, step):
    """One pass of farthest visible point over the integer points ``pts`` (k, 3), whose
    consecutive arcs are free: from each kept point, gallop ahead (1, 2, 4, … points)
    while the arc to the point there is free (:func:`arc_free`, nothing known of the
    ends), bisect between the last free and the first blocked, and keep the point found.
    The indices of the kept points, the first and the last included (see
    :mod:`ma2k_bus.search.shortcut`)."""
    n = pts.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    kept = 1
    stack = np.empty((64, 9))
    i, last = 0, n - 1
    while i < last:
        a0, a1, a2 = pts[i, 0], pts[i, 1], pts[i, 2]
        good, ahead, bad = i + 1, 1, -1  # the next point is always reachable (the input's own arc)
        while True:  # gallop
            ahead *= 2
            j = min(i + ahead, last)
            if arc_free(kind, params, boxes, a0, a1, a2, pts[j, 0], pts[j, 1], pts[j, 2],
                        np.nan, np.nan, step, stack):
                good = j
                if j == last:
                    break
            else:
                bad = j
                break
        if bad >= 0:  # bisect in (good, bad)
            while bad - good > 1:
                mid = (good + bad) // 2
                if arc_free(kind, params, boxes, a0, a1, a2, pts[mid, 0], pts[mid, 1], pts[mid, 2],
                            np.nan, np.nan, step, stack):
                    good = mid
                else:
                    bad = mid
        keep[kept] = good
        kept += 1
        i = good
    return keep[:kept]


# --- the repeat index -------------------------------------------------------------------
#
# Cells of side tolerance + 1 (one node each at most), numbered with one padding cell on
# each side, are grouped in blocks of 8 × 8 × 8; a block's 512 entries are allocated in
# the pool BP when its first node arrives. An entry (int64, 0 for none) is the node's row
# (id + 1) above 24 bits and its offsets in the cell, a byte each (tolerance < 99). The block table is the
# dense array G (block number + 1) or, for ranges too large for it, an open-addressing
# hash HK/HV of the occupied blocks. The explored region's blocks stay few and close
# together in memory, whatever the size of the range.

BLOCK = 512


@njit(cache=True)
def _hash_slot(HK, key):
    mask = HK.shape[0] - 1
    h = (key * np.int64(-7046029254386353131)) >> 20
    return h & mask


@njit(cache=True)
def _block_of(P, G, HK, HV, cx, cy, cz):
    """The block (number + 1, 0 for none) that holds padded cell (cx, cy, cz)."""
    nb = np.int64(P[PNB])
    key = ((cx >> 3) * nb + (cy >> 3)) * nb + (cz >> 3)
    if P[PDENSE] != 0.0:
        return G[key]
    return _hashed_block(HK, HV, key)


@njit(cache=True)
def _hashed_block(HK, HV, key):
    """The block (number + 1, 0 for none) with key ``key`` in the hash of occupied blocks."""
    mask = HK.shape[0] - 1
    s = _hash_slot(HK, key)
    while True:
        k = HK[s]
        if k == key:
            return np.int64(HV[s])
        if k < 0:
            return np.int64(0)
        s = (s + 1) & mask


@njit(cache=True)
def _entry(row, x, y, z, c):
    """A pool entry: the row (node id + 1) and the point's offsets inside its cell."""
    return (row << 24) | ((x % c) << 16) | ((y % c) << 8) | (z % c)


@njit(cache=True)
def index_put(P, C, G, HK, HV, BP, x, y, z, row):
    """Store ``row`` (node id + 1) at the cell of point (x, y, z) (room made: a free block
    in the pool, a free slot in the hash)."""
    c = np.int64(P[PCELL])
    cx, cy, cz = x // c + 1, y // c + 1, z // c + 1
    b = _block_of(P, G, HK, HV, cx, cy, cz)
    if b == 0:
        b = C[CNBLOCKS] + 1
        C[CNBLOCKS] = b
        nb = np.int64(P[PNB])
        key = ((cx >> 3) * nb + (cy >> 3)) * nb + (cz >> 3)
        if P[PDENSE] != 0.0:
            G[key] = b
        else:
            mask = HK.shape[0] - 1
            s = _hash_slot(HK, key)
            while HK[s] >= 0:
                s = (s + 1) & mask
            HK[s] = key
            HV[s] = b
            C[CHCOUNT] += 1
    BP[(b - 1) * BLOCK + (((cx & 7) << 6) | ((cy & 7) << 3) | (cz & 7))] = _entry(row, x, y, z, c)


@njit(cache=True)
def rehash(HK, HV, NK, NV):
    """Copy the hash HK/HV into the empty (all −1) larger NK/NV."""
    mask = NK.shape[0] - 1
    for i in range(HK.shape[0]):
        key = HK[i]
        if key >= 0:
            s = _hash_slot(NK, key)
            while NK[s] >= 0:
                s = (s + 1) & mask
            NK[s] = key
            NV[s] = HV[i]


_NONE_KEY = np.int64(1) << 62  # a lookup's key for an empty cell: larger than any node's


@njit(cache=True)
def _cell_key(e, dx, dy, dz):
    """The key (Chebyshev distance << 40 | row) of pool entry ``e`` from a point, given
    the entry's cell corner minus the point per axis; the largest key for an empty entry."""
    d = max(abs(dx + ((e >> 16) & 255)), abs(dy + ((e >> 8) & 255)), abs(dz + (e & 255)))
    return ((d << 40) | (e >> 24)) if e != 0 else _NONE_KEY


@njit(cache=True)
def _nearest_answer(best, tol):
    """(node, distance) from the least key, (−1, tolerance + 1) when none is within it."""
    d_best = best >> 40
    if best == _NONE_KEY or d_best > tol:
        return np.int64(NO_NODE), tol + 1
    return (best & ((np.int64(1) << 40) - 1)) - 1, d_best


@njit(cache=True)
def nearest_stored(I, P, G, HK, HV, BP, x, y, z):
    """(node, Chebyshev distance) of the stored node nearest to (x, y, z) within the
    tolerance, ties to the lower id; (−1, tolerance + 1) when there is none. The pool's
    entries hold the nodes' offsets in their cells, so the distances are computed from the
    pool alone, without branches: each cell gives the key (distance, row), an empty one
    the largest key, and the least key wins (the lower row on equal distances)."""
    if P[PDENSE] != 0.0:
        return _nearest_dense(P, G, BP, x, y, z)
    return _nearest_hashed(P, HK, HV, BP, x, y, z)


@njit(cache=True)
def _nearest_dense(P, G, BP, x, y, z):
    """:func:`nearest_stored` through the dense block table. The point's own cell first: a
    node there at distance d with 2·d <= tolerance is the answer (every other stored node
    lies more than the tolerance from it, so more than tolerance − d >= d from the point:
    none is nearer, none as near); with tolerance 0 (cells of one point) that cell is the
    whole answer. Else the 27 cells: a column's three cells lie in at most two blocks,
    looked up once per column; an empty block reads the pool's first block and is masked,
    without a branch. Indices are unsigned: no negative-index wrapping."""
    tol = np.int64(P[PTOL])
    c = np.int64(P[PCELL])
    nb = np.int64(P[PNB])
    cx, cy, cz = x // c + 1, y // c + 1, z // c + 1  # coordinates are >= 0: plain division
    blk = np.int64(G[np.uint64(((cx >> 3) * nb + (cy >> 3)) * nb + (cz >> 3))])
    if blk != 0:
        e = BP[np.uint64((blk - 1) * BLOCK + (((cx & 7) << 6) | ((cy & 7) << 3) | (cz & 7)))]
        if e != 0:
            own = _cell_key(e, (cx - 1) * c - x, (cy - 1) * c - y, (cz - 1) * c - z)
            if 2 * (own >> 40) <= tol:
                return _nearest_answer(own, tol)
    best = _NONE_KEY
    if tol == 0:
        return _nearest_answer(best, tol)
    kz0, kz2 = (cz - 1) >> 3, (cz + 1) >> 3
    # per axis as the loops go in: the block key, the offset in the block and the cell's
    # corner minus the point
    for nx in range(cx - 1, cx + 2):
        kx = (nx >> 3) * nb
        ox = (nx & 7) << 6
        bx = (nx - 1) * c - x
        for ny in range(cy - 1, cy + 2):
            kxy = (kx + (ny >> 3)) * nb
            oxy = ox | ((ny & 7) << 3)
            by = (ny - 1) * c - y
            g0 = np.int64(G[np.uint64(kxy + kz0)])
            g2 = np.int64(G[np.uint64(kxy + kz2)])
            for nz in range(cz - 1, cz + 2):
                blk = g0 if (nz >> 3) == kz0 else g2
                e = BP[np.uint64(max(blk - 1, 0) * BLOCK + (oxy | (nz & 7)))]
                best = min(best, _cell_key(e if blk != 0 else np.int64(0), bx, by, (nz - 1) * c - z))
    return _nearest_answer(best, tol)


@njit(cache=True)
def _nearest_hashed(P, HK, HV, BP, x, y, z):
    """:func:`nearest_stored` through the hash of occupied blocks (ranges too large for the
    dense table): the 27 cells around the point (one for tolerance 0), each block looked
    up in the hash."""
    tol = np.int64(P[PTOL])
    c = np.int64(P[PCELL])
    nb = np.int64(P[PNB])
    cx, cy, cz = x // c + 1, y // c + 1, z // c + 1
    reach = 1 if tol > 0 else 0
    best = _NONE_KEY
    for nx in range(cx - reach, cx + reach + 1):
        kx = (nx >> 3) * nb
        ox = (nx & 7) << 6
        bx = (nx - 1) * c - x
        for ny in range(cy - reach, cy + reach + 1):
            kxy = (kx + (ny >> 3)) * nb
            oxy = ox | ((ny & 7) << 3)
            by = (ny - 1) * c - y
            for nz in range(cz - reach, cz + reach + 1):
                blk = _hashed_block(HK, HV, kxy + (nz >> 3))
                e = BP[(blk - 1) * BLOCK + (oxy | (nz & 7))] if blk else np.int64(0)
                best = min(best, _cell_key(e, bx, by, (nz - 1) * c - z))
    return _nearest_answer(best, tol)


# --- OPEN: a binary heap of node ids ordered by (f, h, id) ----------------------------------
#
# Slot i of the heap holds a node id in I[i, HEAP] and that node's key beside it, in
# F[i, FQF] (f) and F[i, FQH] (h): a sift compares slots without reading the nodes' rows,
# which lie all over the tree. Every change of a node's depth or h is followed at once by
# heap_update of that node, so the keys in the slots are always the nodes' own.

@njit(cache=True)
def _before(fa, ha, a, fb, hb, b):
    if fa != fb:
        return fa < fb
    if ha != hb:
        return ha < hb
    return a < b


@njit(cache=True)
def _place(I, F, pos, n, f, h):
    """Node n with key (f, h) into heap slot pos."""
    I[pos, HEAP] = n
    I[n, HPOS] = pos
    F[pos, FQF] = f
    F[pos, FQH] = h


@njit(cache=True)
def _sift_up(I, F, pos):
    n, f, h = I[pos, HEAP], F[pos, FQF], F[pos, FQH]
    while pos > 0:
        up = (pos - 1) >> 1
        m = I[up, HEAP]
        if not _before(f, h, n, F[up, FQF], F[up, FQH], m):
            break
        _place(I, F, pos, m, F[up, FQF], F[up, FQH])
        pos = up
    _place(I, F, pos, n, f, h)
    return pos


@njit(cache=True)
def _sift_down(I, F, C, pos):
    size = C[CHSIZE]
    n, f, h = I[pos, HEAP], F[pos, FQF], F[pos, FQH]
    while True:
        child = 2 * pos + 1
        if child >= size:
            break
        if child + 1 < size and _before(F[child + 1, FQF], F[child + 1, FQH], I[child + 1, HEAP],
                                        F[child, FQF], F[child, FQH], I[child, HEAP]):
            child += 1
        m = I[child, HEAP]
        if not _before(F[child, FQF], F[child, FQH], m, f, h, n):
            break
        _place(I, F, pos, m, F[child, FQF], F[child, FQH])
        pos = child
    _place(I, F, pos, n, f, h)


@njit(cache=True)
def heap_update(I, F, C, P, n):
    """Put node n in OPEN's heap, or move it after its key changed."""
    pos = I[n, HPOS]
    if pos < 0:
        pos = C[CHSIZE]
        C[CHSIZE] += 1
    _place(I, F, pos, n, np.int64(P[PSTEP]) * np.int64(I[n, DEPTH]) + F[n, FH], F[n, FH])
    _sift_down(I, F, C, _sift_up(I, F, pos))


@njit(cache=True)
def heap_pop(I, F, C, P):
    """The best node of the heap, taken off it; −1 when it is empty."""
    size = C[CHSIZE]
    if size == 0:
        return NO_NODE
    n = I[0, HEAP]
    I[n, HPOS] = -1
    size -= 1
    C[CHSIZE] = size
    if size > 0:
        _place(I, F, 0, I[size, HEAP], F[size, FQF], F[size, FQH])
        _sift_down(I, F, C, 0)
    return n


@njit(cache=True)
def pop_best(t, opp):
    """Take the best OPEN node off OPEN and close it; −1 when OPEN is empty."""
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    return _pop_best(I, S, F, C, P, OI, CELLS, OCNT)


# The internal functions take the arrays themselves, not the tuples: numba counts references
# to every array taken out of a tuple, atomically, and that would cost more than the search.

@njit(cache=True)
def _pop_best(I, S, F, C, P, OI, CELLS, OCNT):
    while True:
        n = heap_pop(I, F, C, P)
        if n < 0 or S[n] == OPEN:
            break
    if n >= 0:
        S[n] = CLOSED
        if P[PBI] != 0.0:
            _unlink_own(I, P, OI, CELLS, OCNT, n)
    return n


# --- rules, heuristic, nodes ----------------------------------------------------------------

@njit(cache=True)
def rules(P, out, x, y, z):
    """The six rule vectors at (x, y, z) into out (6, 3): +V1, +V2, +V3, −V1, −V2, −V3."""
    dx = np.int64(P[PTX]) - x
    dy = np.int64(P[PTY]) - y
    dz = np.int64(P[PTZ]) - z
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if norm:
        e10, e11, e12 = dx / norm, dy / norm, dz / norm
    else:
        e10, e11, e12 = 1.0, 0.0, 0.0
    horiz = math.hypot(e10, e11)
    if horiz > 1e-12:
        e20, e21, e22 = -e11 / horiz, e10 / horiz, 0.0
    else:
        e20, e21, e22 = 0.0, 1.0, 0.0
    e30 = e11 * e22 - e12 * e21
    e31 = e12 * e20 - e10 * e22
    e32 = e10 * e21 - e11 * e20
    step = P[PSTEP]
    for r, (a, b, c) in enumerate(((e10, e11, e12), (e20, e21, e22), (e30, e31, e32))):
        scale = step / max(abs(a), abs(b), abs(c))
        out[r, 0] = math.floor(a * scale + 0.5)
        out[r, 1] = math.floor(b * scale + 0.5)
        out[r, 2] = math.floor(c * scale + 0.5)
        out[r + 3, 0] = -out[r, 0]
        out[r + 3, 1] = -out[r, 1]
        out[r + 3, 2] = -out[r, 2]


@njit(cache=True)
def guide_distance(P, H, x, y, z):
    """The guide grid's distance from q to the target: the least, over the grid points at
    the corners of q's grid cell that the grid's free routes reach, of (the point's route
    length + its Chebyshev distance to q); P[PGFAR] + the straight distance where none is
    reached. Inside a cell it changes by at most one per unit of Chebyshev motion, as the
    straight distance does; between cells it jumps where an obstacle parts their corners."""
    s = np.int64(P[PGRID])
    n = np.int64(P[PGN])
    i0, j0, k0 = min(x // s, n - 1), min(y // s, n - 1), min(z // s, n - 1)
    best = np.inf
    for di in range(2):
        i = min(i0 + di, n - 1)
        for dj in range(2):
            j = min(j0 + dj, n - 1)
            for dk in range(2):
                k = min(k0 + dk, n - 1)
                v = H[(i * n + j) * n + k]
                if v < best:
                    v += max(abs(x - i * s), abs(y - j * s), abs(z - k * s))
                    if v < best:
                        best = v
    if best == np.inf:
        tx, ty, tz = np.int64(P[PTX]), np.int64(P[PTY]), np.int64(P[PTZ])
        best = P[PGFAR] + max(abs(x - tx), abs(y - ty), abs(z - tz))
    return best


@njit(cache=True)
def guide_field(kind, params, boxes, s, n, tx, ty, tz, rx, ry, rz, margin):
    """The guide grid's route lengths to the target (n³, float64; inf where no free route
    of the grid reaches): grid points i·s per axis, n per axis, joined to their 26
    neighbours by the motions that are free (:func:`certify`, to pieces of ``params[0]``),
    each of Chebyshev length s; the routes start at the grid points nearest to the target
    with a free motion to it (its cell's corners, else those up to three cells away).
    Dijkstra's algorithm: the lengths are the shortest routes', whatever the order of
    equal keys. Once a corner of the root's (rx, ry, rz) cell is reached with length d, the
    routes longer than d + margin are not worked out: those points get d + margin, a lower
    bound of their length. Returns the field and the clearances computed (a count)."""
    N = n * n * n
    H = np.full(N, np.inf)
    R = np.full(N, np.nan)  # clearances, computed when a point is first reached
    done = np.zeros(N, dtype=np.bool_)
    stack = np.empty((64, 9))
    heap_k = np.empty(N + 64)  # a heap of (length, point), grown by doubling when full
    heap_v = np.empty(N + 64, dtype=np.int64)
    size = 0
    calls = 0
    ri, rj, rk = min(rx // s, n - 1), min(ry // s, n - 1), min(rz // s, n - 1)
    limit = np.inf
    ci, cj, ck = min(tx // s, n - 1), min(ty // s, n - 1), min(tz // s, n - 1)
    ct = clearance(kind, params, boxes, float(tx), float(ty), float(tz))
    calls += 1
    for w in range(1, 4):  # the nearest grid points the target sees: its cell's corners, or wider
        for i in range(max(0, ci - w + 1), min(n, ci + w + 1)):
            for j in range(max(0, cj - w + 1), min(n, cj + w + 1)):
                for k in range(max(0, ck - w + 1), min(n, ck + w + 1)):
                    c = (i * n + j) * n + k
                    if H[c] < np.inf:
                        continue
                    calls += _point_clearance(kind, params, boxes, R, c, i * s, j * s, k * s)
                    if R[c] < 0 or not certify(kind, params, boxes, float(i * s), float(j * s),
                                               float(k * s), float(tx), float(ty), float(tz), R[c], ct, stack):
                        continue
                    H[c] = float(max(abs(tx - i * s), abs(ty - j * s), abs(tz - k * s)))
                    heap_k, heap_v, size = _heap_push(heap_k, heap_v, size, H[c], c)
        if size > 0:
            break
    while size > 0:
        d, c = heap_k[0], heap_v[0]
        size -= 1
        heap_k[0], heap_v[0] = heap_k[size], heap_v[size]
        _push_down(heap_k, heap_v, size)
        if done[c] or d > H[c]:
            continue
        if d > limit:
            for m in range(N):
                if not done[m]:
                    H[m] = limit
            break
        done[c] = True
        i, j, k = c // (n * n), (c // n) % n, c % n
        if limit == np.inf and ri <= i <= ri + 1 and rj <= j <= rj + 1 and rk <= k <= rk + 1:
            limit = d + margin
        for di in range(-1, 2):
            a = i + di
            if a < 0 or a >= n:
                continue
            for dj in range(-1, 2):
                b = j + dj
                if b < 0 or b >= n:
                    continue
                for dk in range(-1, 2):
                    e = k + dk
                    if e < 0 or e >= n or (di == 0 and dj == 0 and dk == 0):
                        continue
                    m = (a * n + b) * n + e
                    if done[m] or d + s >= H[m]:
                        continue
                    calls += _point_clearance(kind, params, boxes, R, m, a * s, b * s, e * s)
                    if R[m] < 0:
                        continue
                    if R[c] + R[m] <= s and not certify(
                            kind, params, boxes, float(i * s), float(j * s), float(k * s),
                            float(a * s), float(b * s), float(e * s), R[c], R[m], stack):
                        continue
                    H[m] = d + s
                    heap_k, heap_v, size = _heap_push(heap_k, heap_v, size, d + s, m)
    return H, calls


@njit(cache=True)
def _point_clearance(kind, params, boxes, R, c, x, y, z):
    """R[c], grid point c's clearance at (x, y, z), worked out when not known yet (NaN);
    the number of clearances this took (0 or 1)."""
    if R[c] == R[c]:
        return 0
    R[c] = clearance(kind, params, boxes, float(x), float(y), float(z))
    return 1


@njit(cache=True)
def _heap_push(K, V, size, key, value):
    """Push (key, value) on the binary min-heap of ``size`` entries in K, V (grown by
    doubling when full); the arrays and the new size."""
    if size == K.shape[0]:
        K2, V2 = np.empty(2 * size), np.empty(2 * size, dtype=np.int64)
        K2[:size], V2[:size] = K, V
        K, V = K2, V2
    K[size], V[size] = key, value
    return K, V, _push_up(K, V, size)


@njit(cache=True)
def _push_up(K, V, size):
    """Sift the entry at ``size`` up a binary min-heap of (key, value); the new size."""
    i = size
    while i > 0:
        up = (i - 1) // 2
        if K[up] < K[i] or (K[up] == K[i] and V[up] <= V[i]):
            break
        K[up], K[i] = K[i], K[up]
        V[up], V[i] = V[i], V[up]
        i = up
    return size + 1


@njit(cache=True)
def _push_down(K, V, size):
    """Sift the entry at the top of a binary min-heap of ``size`` entries down."""
    i = 0
    while True:
        l = 2 * i + 1
        if l >= size:
            return
        r = l + 1
        m = l
        if r < size and (K[r] < K[l] or (K[r] == K[l] and V[r] < V[l])):
            m = r
        if K[i] < K[m] or (K[i] == K[m] and V[i] <= V[m]):
            return
        K[m], K[i] = K[i], K[m]
        V[m], V[i] = V[i], V[m]
        i = m


@njit(cache=True)
def base_heuristic(P, H, x, y, z):
    """h = K1·|α| (degrees) + K2·(distance to the goal region): the straight Chebyshev
    distance (the original's) or the guide grid's (:func:`guide_distance`)."""
    tx, ty, tz = np.int64(P[PTX]), np.int64(P[PTY]), np.int64(P[PTZ])
    d = max(abs(x - tx), abs(y - ty), abs(z - tz))
    if P[PGRID] > 0.0:  # the grid's route less its length at the target, never below the straight distance
        d = max(float(d), guide_distance(P, H, x, y, z) - P[PGOFF])
    h = P[PK2] * max(0.0, d - P[PRADIUS])
    if P[PK1] and P[PAXIS_NORM]:
        rx, ry, rz = np.int64(P[PRX]), np.int64(P[PRY]), np.int64(P[PRZ])
        r0, r1, r2 = x - rx, y - ry, z - rz
        norm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if norm:
            a0, a1, a2 = tx - rx, ty - ry, tz - rz
            cos = (r0 * a0 + r1 * a1 + r2 * a2) / (norm * P[PAXIS_NORM])
            h += P[PK1] * (math.acos(min(1.0, max(-1.0, cos))) * _RAD_TO_DEG)
    return h


@njit(cache=True)
def _add_node(I, S, F, C, P, G, HK, HV, BP, x, y, z, parent, depth, h):
    """Store a new OPEN node (room must have been made) and return its id."""
    n = C[CN]
    C[CN] = n + 1
    I[n, IX], I[n, IY], I[n, IZ] = x, y, z
    I[n, PARENT] = parent
    I[n, DEPTH] = depth
    I[n, CHILD] = NO_NODE
    I[n, HPOS] = -1
    if parent >= 0:
        I[n, SIB] = I[parent, CHILD]
        I[parent, CHILD] = n
    else:
        I[n, SIB] = NO_NODE
    F[n, FH] = h
    F[n, FCLEAR] = 0.0
    S[n] = OPEN
    index_put(P, C, G, HK, HV, BP, x, y, z, n + 1)
    heap_update(I, F, C, P, n)
    return n


@njit(cache=True)
def _target_clearance(P, kind, params, boxes):
    if P[PTARGET_CLEAR] != P[PTARGET_CLEAR]:
        P[PTARGET_CLEAR] = clearance(kind, params, boxes, P[PTX], P[PTY], P[PTZ])
    return P[PTARGET_CLEAR]


@njit(cache=True)
def reaches_target(t, kind, params, boxes, n):
    """The termination test: closer than the goal radius, with a free motion to the target
    (through the points the micro-steps will take)."""
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    return _reaches_target(I, F, P, kind, params, boxes, n, np.empty((64, 9)))


@njit(cache=True)
def _reaches_target(I, F, P, kind, params, boxes, n, stack):
    x, y, z = np.int64(I[n, IX]), np.int64(I[n, IY]), np.int64(I[n, IZ])
    tx, ty, tz = np.int64(P[PTX]), np.int64(P[PTY]), np.int64(P[PTZ])
    if max(abs(x - tx), abs(y - ty), abs(z - tz)) >= P[PRADIUS]:
        return False
    if x == tx and y == ty and z == tz:
        return True
    tc = _target_clearance(P, kind, params, boxes)
    return arc_free(kind, params, boxes, x, y, z, tx, ty, tz, F[n, FCLEAR], tc, np.int64(P[PSTEP]), stack)


@njit(cache=True)
def _redirect(I, S, F, C, P, m, new_parent, new_depth, stack):
    """Point m at new_parent and revise m's and its descendants' depth (OPEN ones move in
    the heap). ``stack`` is scratch room of the tree's capacity."""
    C[CREDIR] += 1
    old = I[m, PARENT]
    prev, c = NO_NODE, I[old, CHILD]
    while c != m:
        prev, c = c, I[c, SIB]
    if prev == NO_NODE:
        I[old, CHILD] = I[m, SIB]
    else:
        I[prev, SIB] = I[m, SIB]
    I[m, PARENT] = new_parent
    I[m, SIB] = I[new_parent, CHILD]
    I[new_parent, CHILD] = m
    delta = I[m, DEPTH] - new_depth
    top = 0
    stack[0] = m
    top = 1
    while top > 0:
        top -= 1
        n = stack[top]
        I[n, DEPTH] -= delta
        if n != m:
            C[CREV] += 1
        if S[n] == OPEN:
            heap_update(I, F, C, P, n)
        c = I[n, CHILD]
        while c != NO_NODE:
            stack[top] = c
            top += 1
            c = I[c, SIB]


# --- one expansion ------------------------------------------------------------------------

@njit(cache=True)
def expand(t, kind, params, boxes, node, scratch, opp):
    """Apply the six rules to ``node`` (already CLOSED) and set the pointers (the module
    doc of :mod:`ma2k_bus.search.astar` is the definition). ``scratch`` is int32 room of
    the tree's capacity; ``opp`` is the bidirectional searcher's state (a dummy for the
    sequential search)."""
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    work, cl, stack = _scratch()
    _expand(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
            kind, params, boxes, node, scratch, work, cl, stack)


@njit(cache=True)
def _expand(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
            kind, params, boxes, node, scratch, work, cl, stack):
    step = np.int64(P[PSTEP])
    umax = np.int64(P[PUMAX])
    tol = np.int64(P[PTOL])
    x, y, z = np.int64(I[node, IX]), np.int64(I[node, IY]), np.int64(I[node, IZ])
    # the caller's room, no allocation here: ``work`` (6, 10) columns 0–2 the rule vectors,
    # 3–5 the successors, 6 the stored node each repeats and 7 its distance, 8 the nodes
    # added, 9 the successor each was; ``cl`` (6,) the successors' clearances; ``stack``
    # certification's
    if P[PFIXED] != 0.0:
        for i in range(6):
            work[i, 0], work[i, 1], work[i, 2] = R[i, 0], R[i, 1], R[i, 2]
    else:
        rules(P, work, x, y, z)
    ns = 0
    for i in range(6):
        s0, s1, s2 = x + work[i, 0], y + work[i, 1], z + work[i, 2]
        if 0 <= min(s0, s1, s2) and max(s0, s1, s2) <= umax:
            work[ns, 3], work[ns, 4], work[ns, 5] = s0, s1, s2
            ns += 1
    C[CEXP] += 1
    if ns == 0:
        return
    own = F[node, FCLEAR]
    known = own <= step  # else every successor lies inside this node's free ball
    # stored nodes lie more than the tolerance apart, so a successor nearer to the parent
    # than half of (tolerance + 1) repeats the parent and no other node: no lookup for it
    # (most often the step back to where the node came from)
    par = I[node, PARENT]
    px, py, pz = np.int64(-(1 << 40)), np.int64(0), np.int64(0)  # no parent: nothing is near
    if par >= 0:
        px, py, pz = np.int64(I[par, IX]), np.int64(I[par, IY]), np.int64(I[par, IZ])
    for i in range(ns):
        d = max(abs(work[i, 3] - px), abs(work[i, 4] - py), abs(work[i, 5] - pz))
        if 2 * d <= tol:
            work[i, 6], work[i, 7] = par, d
        else:
            work[i, 6], work[i, 7] = nearest_stored(I, P, G, HK, HV, BP, work[i, 3], work[i, 4], work[i, 5])
    if known:
        # a successor is free when it lies inside the free ball of the stored node it
        # repeats (whose clearance is known); the others' clearances are computed
        k = 0
        for i in range(ns):
            m = work[i, 6]
            if m != NO_NODE and work[i, 7] < F[m, FCLEAR]:
                c = F[m, FCLEAR] - work[i, 7]
            else:
                C[CCLEARANCES] += 1
                c = clearance(kind, params, boxes, float(work[i, 3]), float(work[i, 4]), float(work[i, 5]))
            if c >= 0:
                work[k, 3], work[k, 4], work[k, 5] = work[i, 3], work[i, 4], work[i, 5]
                cl[k], work[k, 6], work[k, 7] = c, work[i, 6], work[i, 7]
                k += 1
        ns = k
        if ns == 0:
            return
    C[CGEN] += ns
    if known:
        # the motions the two free balls do not cover, to successors that are no stored
        # node's repeat, are certified; a blocked one is dropped
        k = 0
        for i in range(ns):
            keep = True
            if work[i, 6] == NO_NODE and own + cl[i] <= step:
                C[CCERTIFIED] += 1
                keep = certify(kind, params, boxes, float(x), float(y), float(z), float(work[i, 3]),
                               float(work[i, 4]), float(work[i, 5]), own, cl[i], stack)
            if keep:
                work[k, 3], work[k, 4], work[k, 5] = work[i, 3], work[i, 4], work[i, 5]
                cl[k], work[k, 6], work[k, 7] = cl[i], work[i, 6], work[i, 7]
                k += 1
        ns = k
    new_depth = I[node, DEPTH] + 1
    na = 0
    for i in range(ns):
        s0, s1, s2 = work[i, 3], work[i, 4], work[i, 5]
        m, md = work[i, 6], work[i, 7]
        for j in range(na):  # nodes added by this expansion are not in the index's answer
            sib = work[j, 8]
            sd = max(abs(I[sib, IX] - s0), abs(I[sib, IY] - s1), abs(I[sib, IZ] - s2))
            if sd <= tol and (m == NO_NODE or sd < md or (sd == md and sib < m)):
                m, md = sib, sd
        if m == NO_NODE:
            h = _node_heuristic(P, H, OI, OC, OG, CELLS, OCNT, OSCR, SUB, s0, s1, s2, node)
            work[na, 8] = _add_node(I, S, F, C, P, G, HK, HV, BP, s0, s1, s2, node, new_depth, h)
            if P[PBI] != 0.0:
                _record_opposite(I, P, B, OI, CELLS, OWN_MAX, OCNT, OSCR, work[na, 8])
            work[na, 9] = i
            na += 1
            continue
        C[CREP] += 1
        if new_depth < I[m, DEPTH] and arc_free(
                kind, params, boxes, x, y, z, np.int64(I[m, IX]), np.int64(I[m, IY]),
                np.int64(I[m, IZ]), own, F[m, FCLEAR], step, stack):
            _redirect(I, S, F, C, P, m, node, new_depth, scratch)
    for j in range(na):
        n = work[j, 8]
        if known:
            F[n, FCLEAR] = cl[work[j, 9]]
        else:
            F[n, FCLEAR] = clearance(kind, params, boxes, float(I[n, IX]), float(I[n, IY]),
                                     float(I[n, IZ]))



# --- the bidirectional searcher -------------------------------------------------------------
#
# ``opp`` is the tuple (B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB):
#   B (cap, 3) float64 per own node: h without the opposite terms, distance to the nearest
#     opposite node, that node's g; OI (cap, 3) int32: its id, and the node's links in its
#     coarse cell's list of OPEN nodes (previous, next);
#   OC (ocap, 4) int32: the opposite nodes received (x, y, z, next node in the same fine
#     cell); OG (ocap,) their g;
#   CELLS (ncells, 16) int32 per coarse cell: newest opposite node + 1 (0: none), first own
#     OPEN node + 1 (0: none; zeros, so that a new index writes only the cells its nodes
#     reach), its record's number in SUB (column 2, while it holds opposite nodes), its
#     place in the list of the cells that hold own OPEN nodes now (column 4, while it does:
#     entry i of column 3 is the i-th such cell, its low corner in columns 7–9; columns 5
#     and 6 are not used); in columns 10–15 (BOX) the bounding box of the cell's opposite nodes;
#     OWN_MAX (ncells,) a bound of the nearest-opposite distance of the cell's own OPEN
#     nodes;
#   OCNT int64 counters (below); OSCR float64 scratch;
#   SUB int64: per super cell (4 × 4 × 4 coarse cells) a word with a bit per coarse cell
#     that holds opposite nodes; then the occupied super cells, four words each (number,
#     low corner); then per super cell the bounding box of its nodes (six words: low, high;
#     high x below low x while it has none); then a record of _REC words per occupied
#     coarse cell, in the order the cells first received a node (CELLS column 2: its
#     number), grown as cells are: the cell cut into 4 × 4 × 4 fine cells, one bit per
#     fine cell that holds opposite nodes, then each fine cell's head word (0 for none):
#     its newest node's id + 1 << HEAD_ID, a bit (HEAD_MORE) when older ones follow in OC,
#     the node's offsets in the fine cell (8 bits each: x << 16 | y << 8 | z); and last a
#     word of room for a query's candidate coarse cells (the i-th in the i-th record). A
#     query looks only into the super cells and coarse cells whose nodes' boxes its bound
#     reaches, and into their fine cells within it. The records are packed, so the pages
#     a search touches are about as many as its occupied cells need.
# A sequential search passes a dummy tuple of the same types (P[PBI] = 0).

_SMALL = 32  # below this many opposite nodes a query looks at all of them
BOX = 10  # CELLS columns 10-15: the bounding box of the cell's opposite nodes (low, high)
HEAD_ID, HEAD_MORE = 25, 24  # a fine cell's head word: id + 1 << 25 | more << 24 | offsets
# the position of a 64-bit word's only set bit: (bit · _DEBRUIJN) >> 58 indexes _BIT
_DEBRUIJN = np.int64(0x03F79D71B4CB0A89)
_BIT = np.zeros(64, dtype=np.int64)
for _i in range(64):
    _BIT[(((1 << _i) * 0x03F79D71B4CB0A89) & ((1 << 64) - 1)) >> 58] = _i
del _i


@njit(cache=True)
def _coarse(P, x, y, z):
    side = np.int64(P[PCSIDE])
    k = np.int64(P[PCK])
    return ((x // side) * k + y // side) * k + z // side


@njit(cache=True)
def _box_gap(CELLS, cell, x, y, z):
    """Chebyshev distance from (x, y, z) to the bounding box of the opposite nodes of coarse
    cell ``cell`` (which holds some; 0 inside): none of them is nearer."""
    return max(0, CELLS[cell, BOX] - x, x - CELLS[cell, BOX + 3], CELLS[cell, BOX + 1] - y,
               y - CELLS[cell, BOX + 4], CELLS[cell, BOX + 2] - z, z - CELLS[cell, BOX + 5])


@njit(cache=True)
def opposite_add(P, opp, bc, bg):
    """Add the opposite nodes bc (k, 3) with g bg (k,) to the index (room made)."""
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    _opposite_add(P, OC, OG, CELLS, OCNT, SUB, bc, bg, 0, bc.shape[0])


@njit(cache=True)
def _opposite_add(P, OC, OG, CELLS, OCNT, SUB, J, JG, first_j, last_j):
    """Add rows first_j..last_j − 1 of J (x, y, z in its first columns) with g JG."""
    side = np.int64(P[PCSIDE])
    fine = side >> 2
    for j in range(first_j, last_j):
        i = OCNT[ON_OPP]
        OCNT[ON_OPP] = i + 1
        x, y, z = np.int64(J[j, 0]), np.int64(J[j, 1]), np.int64(J[j, 2])
        OC[i, 0], OC[i, 1], OC[i, 2] = x, y, z
        OG[i] = JG[j]
        cell = _coarse(P, x, y, z)
        if CELLS[cell, 0] == 0:  # a new occupied cell: its record, its super cell's bit
            CELLS[cell, 2] = OCNT[ON_OCC_OPP]
            OCNT[ON_OCC_OPP] += 1
            _super_add(P, OCNT, SUB, x // side, y // side, z // side)
            CELLS[cell, BOX], CELLS[cell, BOX + 1], CELLS[cell, BOX + 2] = x, y, z
            CELLS[cell, BOX + 3], CELLS[cell, BOX + 4], CELLS[cell, BOX + 5] = x, y, z
        else:  # the bounding box of the cell's nodes
            CELLS[cell, BOX] = min(CELLS[cell, BOX], x)
            CELLS[cell, BOX + 1] = min(CELLS[cell, BOX + 1], y)
            CELLS[cell, BOX + 2] = min(CELLS[cell, BOX + 2], z)
            CELLS[cell, BOX + 3] = max(CELLS[cell, BOX + 3], x)
            CELLS[cell, BOX + 4] = max(CELLS[cell, BOX + 4], y)
            CELLS[cell, BOX + 5] = max(CELLS[cell, BOX + 5], z)
        CELLS[cell, 0] = i + 1
        _super_box(P, SUB, x, y, z)
        # a fine cell's list runs from the newest node to the oldest; its head word holds
        # the newest node itself (id + 1, a bit when more follow, its offsets in the fine
        # cell), so a query reads the nodes of most fine cells without OC
        f = (((x % side) // fine) << 4) | (((y % side) // fine) << 2) | ((z % side) // fine)
        row = _record(P, CELLS, cell)
        s = row + 1 + f
        prev = SUB[s]
        OC[i, 3] = (prev >> HEAD_ID) - 1
        SUB[s] = (((i + 1) << HEAD_ID) | (np.int64(prev != 0) << HEAD_MORE)
                  | (((x % side) % fine) << 16) | (((y % side) % fine) << 8) | ((z % side) % fine))
        SUB[row] |= np.int64(1) << f  # the cell's occupied fine cells


_REC = 66  # SUB's words per occupied coarse cell: its fine cells' bits, their 64 head words, a candidate


@njit(cache=True)
def sub_words(P, records):
    """SUB's words up to the end of record ``records`` - 1: the super cells' words, then
    the records of the occupied coarse cells (also where record ``records`` begins)."""
    ks = (np.int64(P[PCK]) + 3) >> 2
    return 11 * ks * ks * ks + _REC * np.int64(records)


@njit(cache=True)
def _record(P, CELLS, cell):
    """Where the record of occupied coarse cell ``cell`` begins in SUB: the records follow
    the super cells' words, in the order the cells first received a node."""
    return sub_words(P, CELLS[cell, 2])


@njit(cache=True)
def _super_add(P, OCNT, SUB, cx, cy, cz):
    """Coarse cell (cx, cy, cz) holds opposite nodes now: its bit in its super cell's word,
    and the super cell in the list of occupied ones (with its low corner) if it is new."""
    k = np.int64(P[PCK])
    ks = (k + 3) >> 2
    sc = ((cx >> 2) * ks + (cy >> 2)) * ks + (cz >> 2)  # the super cells' words come first in SUB
    if SUB[sc] == 0:
        side = np.int64(P[PCSIDE])
        row = ks * ks * ks + 4 * OCNT[ON_OCC_SUP]
        SUB[row], SUB[row + 1], SUB[row + 2], SUB[row + 3] = sc, (cx >> 2) * 4 * side, (cy >> 2) * 4 * side, (cz >> 2) * 4 * side
        OCNT[ON_OCC_SUP] += 1
    SUB[sc] |= np.int64(1) << (((cx & 3) << 4) | ((cy & 3) << 2) | (cz & 3))


@njit(cache=True)
def _super_box(P, SUB, x, y, z):
    """Take opposite node (x, y, z) into the bounding box of its super cell's nodes (six
    words per super cell after the list of occupied ones: low x, y, z, high x, y, z). A box
    is empty while its high x is below its low x (SUB is made with −1 and 0 there), and
    the first node sets it."""
    side = np.int64(P[PCSIDE])
    k = np.int64(P[PCK])
    ks = (k + 3) >> 2
    sc = (((x // side) >> 2) * ks + ((y // side) >> 2)) * ks + ((z // side) >> 2)
    at = 5 * ks * ks * ks + 6 * sc
    if SUB[at + 3] < SUB[at]:  # empty (high below low)
        SUB[at], SUB[at + 1], SUB[at + 2], SUB[at + 3], SUB[at + 4], SUB[at + 5] = x, y, z, x, y, z
    else:
        SUB[at], SUB[at + 3] = min(SUB[at], x), max(SUB[at + 3], x)
        SUB[at + 1], SUB[at + 4] = min(SUB[at + 1], y), max(SUB[at + 4], y)
        SUB[at + 2], SUB[at + 5] = min(SUB[at + 2], z), max(SUB[at + 5], z)


@njit(cache=True)
def _sub_range(v, r, corner, unit):
    """The sub-cells (0..3 along one axis, ``unit`` wide from ``corner``) that the interval
    v − r .. v + r reaches: (lo, hi), empty when lo > hi."""
    return max(0, (v - r - corner) // unit), min(3, (v + r - corner) // unit)


@njit(cache=True)
def _low_bit(m):
    """The position of the lowest set bit of ``m`` (not 0), and ``m`` without it."""
    low = m & -m
    return _BIT[((low * _DEBRUIJN) >> 58) & 63], m ^ low


@njit(cache=True)
def _list_min(OC, n, x, y, z, key):
    """The least of ``key`` and the keys (distance << 32 | id) of the opposite nodes of the
    fine cell's list that goes on from node ``n`` (−1: none)."""
    while n >= 0:
        d = max(abs(OC[n, 0] - x), abs(OC[n, 1] - y), abs(OC[n, 2] - z))
        key = min(key, (np.int64(d) << 32) | n)
        n = np.int64(OC[n, 3])
    return key


@njit(cache=True)
def _range_bits(lo0, hi0, lo1, hi1, lo2, hi2):
    """The bits (i << 4 | j << 2 | k) of the 4 x 4 x 4 sub-cells i in lo0..hi0, j in
    lo1..hi1, k in lo2..hi2 (each range inside 0..3 and not empty)."""
    mx = np.int64(-1) if hi0 - lo0 == 3 else ((np.int64(1) << (16 * (hi0 - lo0 + 1))) - 1) << (16 * lo0)
    my = (((np.int64(1) << (4 * (hi1 - lo1 + 1))) - 1) << (4 * lo1)) * np.int64(0x0001000100010001)
    mz = (((np.int64(1) << (hi2 - lo2 + 1)) - 1) << lo2) * np.int64(0x1111111111111111)
    return mx & my & mz


@njit(cache=True)
def _scan_cell(P, OC, CELLS, SUB, cell, c0, c1, c2, x, y, z, key):
    """The least of ``key`` and the keys (distance << 32 | id) of the nodes of coarse cell
    ``cell`` (low corner c0, c1, c2) that lie in its fine cells within the bound
    ``key >> 32`` of (x, y, z): no node of the others can be nearer than the bound."""
    fine = np.int64(P[PCSIDE]) >> 2
    r = key >> 32
    lo0, hi0 = _sub_range(x, r, c0, fine)
    lo1, hi1 = _sub_range(y, r, c1, fine)
    lo2, hi2 = _sub_range(z, r, c2, fine)
    if hi0 < lo0 or hi1 < lo1 or hi2 < lo2:  # the bound does not reach the cell
        return key
    # the fine cells within the bound that hold nodes: the newest node of each from its
    # head word, the others (few: most fine cells hold one node) from OC
    row = _record(P, CELLS, cell)
    m = _range_bits(lo0, hi0, lo1, hi1, lo2, hi2) & SUB[row]
    while m != 0:
        b, m = _low_bit(m)
        w = SUB[row + 1 + b]
        n = (w >> HEAD_ID) - 1
        d = max(abs(c0 + (b >> 4) * fine + ((w >> 16) & 255) - x),
                abs(c1 + ((b >> 2) & 3) * fine + ((w >> 8) & 255) - y),
                abs(c2 + (b & 3) * fine + (w & 255) - z))
        key = min(key, (d << 32) | n)
        if (w >> HEAD_MORE) & 1:
            key = _list_min(OC, np.int64(OC[n, 3]), x, y, z, key)
    return key


@njit(cache=True)
def opposite_nearest(P, opp, x, y, z, hint):
    """(id, Chebyshev distance, g) of the opposite node nearest to (x, y, z) (see
    :func:`_opposite_nearest`)."""
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    return _opposite_nearest(P, OC, OG, CELLS, OCNT, SUB, x, y, z, hint)


@njit(cache=True)
def _opposite_nearest(P, OC, OG, CELLS, OCNT, SUB, x, y, z, hint):
    """(id, Chebyshev distance, g) of the opposite node nearest to (x, y, z), ties to the
    lower id (the least key distance << 32 | id); ``hint``, a node likely to be near (the
    parent's nearest), bounds the search from the start (the answer does not depend on
    it). The index must not be empty."""
    n = OCNT[ON_OPP]
    key = np.int64(1) << 62
    if n <= _SMALL:
        for j in range(n):
            d = max(abs(OC[j, 0] - x), abs(OC[j, 1] - y), abs(OC[j, 2] - z))
            key = min(key, (np.int64(d) << 32) | j)
        best = key & 0xFFFFFFFF
        return best, key >> 32, OG[best]
    if hint >= 0:
        d = max(abs(OC[hint, 0] - x), abs(OC[hint, 1] - y), abs(OC[hint, 2] - z))
        key = (np.int64(d) << 32) | hint
    key = _nearest_within(P, OC, CELLS, OCNT, SUB, x, y, z, key, hint >= 0)
    best = key & 0xFFFFFFFF
    return best, key >> 32, OG[best]


@njit(cache=True)
def _nearest_within(P, OC, CELLS, OCNT, SUB, x, y, z, key, bounded):
    """The least of ``key`` and the keys of the opposite nodes within its bound
    (``key >> 32``; ``bounded``: the bound is small enough to look at the cells around the
    point rather than at every occupied one)."""
    best_d = key >> 32
    side = np.int64(P[PCSIDE])
    k = np.int64(P[PCK])
    occupied = OCNT[ON_OCC_OPP]
    span = 2 * (best_d // side + 1) + 1
    if bounded and span * span * span < occupied:
        # every cell within the bound, from a box of cells around the point
        lo0, lo1, lo2 = max(0, (x - best_d) // side), max(0, (y - best_d) // side), max(0, (z - best_d) // side)
        hi0, hi1, hi2 = min(k - 1, (x + best_d) // side), min(k - 1, (y + best_d) // side), min(k - 1, (z + best_d) // side)
        for cx in range(lo0, hi0 + 1):
            for cy in range(lo1, hi1 + 1):
                for cz in range(lo2, hi2 + 1):
                    cell = (cx * k + cy) * k + cz
                    if CELLS[cell, 0] != 0 and _box_gap(CELLS, cell, x, y, z) <= (key >> 32):
                        key = _scan_cell(P, OC, CELLS, SUB, cell, cx * side, cy * side, cz * side, x, y, z, key)
    else:
        # the occupied super cells within the bound, and in each the occupied coarse cells
        # within it
        ks = (k + 3) >> 2
        rows = ks * ks * ks
        r = key >> 32
        boxes = rows + 4 * ks * ks * ks  # the super cells' boxes, six words each
        # the room for the candidate cells (box gap << 32 | cell): the last word of each
        # occupied coarse cell's record, the i-th candidate in the i-th record
        cand = boxes + 6 * ks * ks * ks + _REC - 1
        nc = 0
        for i in range(OCNT[ON_OCC_SUP]):
            row = rows + 4 * i
            at = boxes + 6 * SUB[row]
            if max(SUB[at] - x, x - SUB[at + 3], SUB[at + 1] - y, y - SUB[at + 4], SUB[at + 2] - z,
                   z - SUB[at + 5]) > r:  # the bound does not reach the super cell's nodes
                continue
            s0, s1, s2 = SUB[row + 1], SUB[row + 2], SUB[row + 3]
            lo0, hi0 = _sub_range(x, r, s0, side)
            lo1, hi1 = _sub_range(y, r, s1, side)
            lo2, hi2 = _sub_range(z, r, s2, side)
            m = _range_bits(lo0, hi0, lo1, hi1, lo2, hi2) & SUB[SUB[row]]
            q0, q1, q2 = s0 // side, s1 // side, s2 // side  # the super cell's first coarse cell
            while m != 0:
                b, m = _low_bit(m)
                cell = ((q0 + (b >> 4)) * k + q1 + ((b >> 2) & 3)) * k + q2 + (b & 3)
                g = _box_gap(CELLS, cell, x, y, z)
                if g <= r:
                    SUB[cand + _REC * nc] = (np.int64(g) << 32) | cell
                    nc += 1
        # the nearest boxes first: their nodes bring the bound down to the answer, and the
        # query stops at the first box beyond it
        while nc > 0:
            j = cand
            for i in range(cand + _REC, cand + _REC * nc, _REC):
                if SUB[i] < SUB[j]:
                    j = i
            c = SUB[j]
            if (c >> 32) > (key >> 32):
                break
            nc -= 1
            SUB[j] = SUB[cand + _REC * nc]
            cell = c & 0xFFFFFFFF
            key = _scan_cell(P, OC, CELLS, SUB, cell, (cell // (k * k)) * side, ((cell // k) % k) * side,
                             (cell % k) * side, x, y, z, key)
    return key


@njit(cache=True)
def _record_opposite(I, P, B, OI, CELLS, OWN_MAX, OCNT, OSCR, n):
    """Store what node_heuristic found of the opposite tree for the new node n, and put n
    in its coarse cell's list of OPEN nodes."""
    OI[n, 0] = np.int64(OSCR[0])
    B[n, 0] = OSCR[2]
    B[n, 1] = OSCR[1]
    B[n, 2] = OSCR[3]
    cell = _coarse(P, np.int64(I[n, IX]), np.int64(I[n, IY]), np.int64(I[n, IZ]))
    head = CELLS[cell, 1] - 1
    if head < 0:  # no OPEN node there now: the cell joins the list of those with some
        i = OCNT[ON_OCC_OWN]
        side = np.int64(P[PCSIDE])
        CELLS[i, 3] = cell
        CELLS[i, 7] = (I[n, IX] // side) * side
        CELLS[i, 8] = (I[n, IY] // side) * side
        CELLS[i, 9] = (I[n, IZ] // side) * side
        CELLS[cell, 4] = i
        OCNT[ON_OCC_OWN] = i + 1
        OWN_MAX[cell] = B[n, 1]
    OI[n, 1] = -1
    OI[n, 2] = head
    if head >= 0:
        OI[head, 1] = n
    CELLS[cell, 1] = n + 1
    if B[n, 1] > OWN_MAX[cell]:
        OWN_MAX[cell] = B[n, 1]


@njit(cache=True)
def _unlink_own(I, P, OI, CELLS, OCNT, n):
    """Take node n (closed) out of its coarse cell's list of OPEN nodes; a cell left with
    none leaves the list of cells that hold some (the last entry takes its place)."""
    prev, nxt = OI[n, 1], OI[n, 2]
    if prev >= 0:
        OI[prev, 2] = nxt
    else:
        cell = _coarse(P, np.int64(I[n, IX]), np.int64(I[n, IY]), np.int64(I[n, IZ]))
        CELLS[cell, 1] = nxt + 1
        if nxt < 0:
            i, last = CELLS[cell, 4], OCNT[ON_OCC_OWN] - 1
            moved = CELLS[last, 3]
            CELLS[i, 3], CELLS[i, 7], CELLS[i, 8], CELLS[i, 9] = moved, CELLS[last, 7], CELLS[last, 8], CELLS[last, 9]
            CELLS[moved, 4] = i
            OCNT[ON_OCC_OWN] = last
    if nxt >= 0:
        OI[nxt, 1] = prev


@njit(cache=True)
def node_heuristic(t, opp, x, y, z, parent):
    """:func:`_node_heuristic` of the tree ``t``."""
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    return _node_heuristic(P, H, OI, OC, OG, CELLS, OCNT, OSCR, SUB, x, y, z, parent)


@njit(cache=True)
def _node_heuristic(P, H, OI, OC, OG, CELLS, OCNT, OSCR, SUB, x, y, z, parent):
    """The heuristic of a new node: the sequential one, plus K3 · (distance to the nearest
    opposite node) + K4 · (its depth) for a bidirectional searcher (what was found is kept
    in the scratch, for :func:`_record_opposite`)."""
    base = base_heuristic(P, H, x, y, z)
    if P[PBI] == 0.0:
        return base
    hint = np.int64(OI[parent, 0]) if parent >= 0 else np.int64(-1)
    oid, od, og = _opposite_nearest(P, OC, OG, CELLS, OCNT, SUB, x, y, z, hint)
    OSCR[0], OSCR[1], OSCR[2], OSCR[3] = oid, od, base, og
    return base + P[PK3] * od + P[PK4G] * og


@njit(cache=True)
def receive(t, opp, bc, bg):
    """:func:`_receive` into the tree ``t``."""
    I, S, F, C, P, R, G, HK, HV, BP, H = _borrow_tree(t)
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = _borrow_opp(opp)
    _receive(I, F, C, P, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, SUB, _borrow(bc), _borrow(bg), 0, bc.shape[0])


@njit(cache=True)
def _receive(I, F, C, P, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, SUB, J, JG, first_j, last_j):
    """Add the opposite side's new nodes (rows first_j..last_j − 1 of J, the first three
    columns, and of JG: the batch itself, or the other side's own arrays); bring every OPEN
    node's nearest opposite node up to date against them (ties keep the older node),
    recompute its h and move it in OPEN. Coarse cells whose OPEN nodes are all nearer to
    their opposite node than the batch's bounding box is to the cell are skipped, and so
    are such nodes in the other cells."""
    if last_j <= first_j:
        return
    first = OCNT[ON_OPP]
    _opposite_add(P, OC, OG, CELLS, OCNT, SUB, J, JG, first_j, last_j)
    lo0, lo1, lo2 = J[first_j, 0], J[first_j, 1], J[first_j, 2]
    hi0, hi1, hi2 = lo0, lo1, lo2
    for j in range(first_j + 1, last_j):
        lo0, lo1, lo2 = min(lo0, J[j, 0]), min(lo1, J[j, 1]), min(lo2, J[j, 2])
        hi0, hi1, hi2 = max(hi0, J[j, 0]), max(hi1, J[j, 1]), max(hi2, J[j, 2])
    side = np.int64(P[PCSIDE])
    k3, k4g = P[PK3], P[PK4G]
    for i in range(OCNT[ON_OCC_OWN]):  # the cells that hold OPEN nodes
        cell = CELLS[i, 3]
        # the gap between the cell (from its low corner, listed beside it) and the batch's
        # bounding box
        c0, c1, c2 = CELLS[i, 7], CELLS[i, 8], CELLS[i, 9]
        gap = max(0, c0 - hi0, lo0 - (c0 + side - 1), c1 - hi1, lo1 - (c1 + side - 1),
                  c2 - hi2, lo2 - (c2 + side - 1))
        if gap >= OWN_MAX[cell]:
            continue
        top = 0.0
        n = CELLS[cell, 1] - 1
        while n >= 0:
            x, y, z = I[n, IX], I[n, IY], I[n, IZ]
            # the node's gap to the batch's bounding box: no batch node is nearer than that
            g = max(lo0 - x, x - hi0, lo1 - y, y - hi1, lo2 - z, z - hi2)
            if g >= B[n, 1]:
                if B[n, 1] > top:
                    top = B[n, 1]
                n = OI[n, 2]
                continue
            bkey = np.int64(1) << 62  # the least (distance << 32 | index): ties to the older
            for j in range(first_j, last_j):
                d = max(abs(x - J[j, 0]), abs(y - J[j, 1]), abs(z - J[j, 2]))
                bkey = min(bkey, (np.int64(d) << 32) | (j - first_j))
            bj, bd = bkey & 0xFFFFFFFF, bkey >> 32
            if bd < B[n, 1]:
                OI[n, 0] = first + bj
                B[n, 1] = bd
                B[n, 2] = JG[first_j + bj]
                F[n, FH] = B[n, 0] + k3 * B[n, 1] + k4g * B[n, 2]
                heap_update(I, F, C, P, n)
            if B[n, 1] > top:
                top = B[n, 1]
            n = OI[n, 2]
        OWN_MAX[cell] = top


@njit(cache=True)
def _meets(I, F, P, B, OI, OC, kind, params, boxes, node, stack):
    """The opposite node that ``node`` meets (within the meeting tolerance, free motion),
    −1 for none."""
    if B[node, 1] > P[PMEET]:
        return -1
    o = np.int64(OI[node, 0])
    x, y, z = np.int64(I[node, IX]), np.int64(I[node, IY]), np.int64(I[node, IZ])
    ox, oy, oz = np.int64(OC[o, 0]), np.int64(OC[o, 1]), np.int64(OC[o, 2])
    if (ox == x and oy == y and oz == z) or arc_free(kind, params, boxes, x, y, z, ox, oy, oz,
                                                     F[node, FCLEAR], np.nan, np.int64(P[PSTEP]), stack):
        return o
    return -1


@njit(cache=True)
def run_round(t, kind, params, boxes, opp, scratch):
    """Up to K5 expansions (room for 6 · K5 nodes made): SOLVED when this side met the other
    tree (OCNT[OMEET_OWN], OCNT[OMEET_OPP]: −2 for the target itself), NO_PATH when OPEN
    ran out, NODE_LIMIT at the node limit, else RUNNING."""
    I, S, F, C, P, R, G, HK, HV, BP, H = _borrow_tree(t)
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = _borrow_opp(opp)
    work, cl, stack = _scratch()
    return _run_round(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
                      kind, _borrow(params), _borrow(boxes), _borrow(scratch), work, cl, stack)


@njit(cache=True)
def _run_round(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
               kind, params, boxes, scratch, work, cl, stack):
    step = np.int64(P[PSTEP])
    for _ in range(np.int64(P[PK5])):
        node = _pop_best(I, S, F, C, P, OI, CELLS, OCNT)
        if node < 0:
            return NO_PATH
        o = _meets(I, F, P, B, OI, OC, kind, params, boxes, node, stack)
        if o < 0 and _reaches_target(I, F, P, kind, params, boxes, node, stack):
            o = -2
        if o != -1:
            if OCNT[OMODE] == 0:  # meeting "first": the search ends here
                OCNT[OMEET_OWN] = node
                OCNT[OMEET_OPP] = o
                return SOLVED
            # meeting "best": note it, and search on
            if OCNT[OFIRST] < 0:
                OCNT[OFIRST] = C[CROUNDS]
            _offer_meeting(I, OC, OG, OCNT, node, o, step)
            if OCNT[OBEST_COST] == 0:  # the two roots coincide: nothing can be cheaper
                return SOLVED
        _expand(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
                kind, params, boxes, node, scratch, work, cl, stack)
        if C[CGEN] >= np.int64(P[PMAXN]):
            return NODE_LIMIT
    C[CROUNDS] += 1
    return RUNNING


@njit(cache=True)
def _meeting_cost(I, OC, OG, node, o, step):
    """The joined path's cost through own ``node`` and opposite node ``o`` (−2: the target
    region), in units: step · (own depth + 1 for the meeting arc) + the opposite g (the arc
    is not counted when the two coincide)."""
    cost = step * np.int64(I[node, DEPTH])
    if o == -2:
        return cost + step
    if OC[o, 0] != I[node, IX] or OC[o, 1] != I[node, IY] or OC[o, 2] != I[node, IZ]:
        cost += step
    return cost + np.int64(OG[o])


@njit(cache=True)
def _offer_meeting(I, OC, OG, OCNT, node, o, step):
    """Keep (node, o) as the cheapest meeting when it is cheaper than the one kept (ties
    keep the older)."""
    cost = _meeting_cost(I, OC, OG, node, o, step)
    if OCNT[OBEST_OWN] < 0 or cost < OCNT[OBEST_COST]:
        OCNT[OBEST_OWN], OCNT[OBEST_OPP], OCNT[OBEST_COST] = node, o, cost


@njit(cache=True)
def best_meeting(t, kind, params, boxes, opp):
    """Meeting "best" at the end: every own node is joined to its nearest opposite node when
    they are within the meeting tolerance and the motion between them is free; the cheapest
    of these and of the meetings found during the search (ties: the one kept first, then
    the lower node id) goes to OCNT[OMEET_OWN], OCNT[OMEET_OPP] (cost OCNT[OBEST_COST]).
    Returns whether there is one."""
    I, S, F, C, P, R, G, HK, HV, BP, H = _borrow_tree(t)
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = _borrow_opp(opp)
    params, boxes = _borrow(params), _borrow(boxes)
    stack = np.empty((64, 9))
    step = np.int64(P[PSTEP])
    meet = np.int64(P[PMEET])
    if OCNT[OBEST_OWN] >= 0:  # the kept one with the tree's depths of now
        OCNT[OBEST_COST] = _meeting_cost(I, OC, OG, OCNT[OBEST_OWN], OCNT[OBEST_OPP], step)
    for n in range(C[CN]):
        x, y, z = np.int64(I[n, IX]), np.int64(I[n, IY]), np.int64(I[n, IZ])
        # the nearest opposite node if it is within the meeting tolerance (the cells around)
        key = _nearest_within(P, OC, CELLS, OCNT, SUB, x, y, z, (meet << 32) | 0xFFFFFFFF, True)
        o, d = key & 0xFFFFFFFF, key >> 32
        if o == 0xFFFFFFFF:
            continue
        cost = _meeting_cost(I, OC, OG, n, o, step)
        if OCNT[OBEST_OWN] >= 0 and cost >= OCNT[OBEST_COST]:
            continue
        if d == 0 or arc_free(kind, params, boxes, x, y, z, np.int64(OC[o, 0]), np.int64(OC[o, 1]),
                              np.int64(OC[o, 2]), F[n, FCLEAR], np.nan, step, stack):
            OCNT[OBEST_OWN], OCNT[OBEST_OPP], OCNT[OBEST_COST] = n, o, cost
    OCNT[OMEET_OWN], OCNT[OMEET_OPP] = OCNT[OBEST_OWN], OCNT[OBEST_OPP]
    return OCNT[OBEST_OWN] >= 0


@njit(cache=True)
def _no_room(I, C, P, HK, BP, OC, OCNT, SUB, room):
    """Whether a round or an expansion adding ``room`` nodes (and receiving as many
    opposite ones) might not fit."""
    return (C[CN] + room > I.shape[0] or OC.shape[0] < OCNT[ON_OPP] + room
            or SUB.shape[0] < sub_words(P, OCNT[ON_OCC_OPP] + room)
            or (C[CNBLOCKS] + room) * BLOCK > BP.shape[0]
            or (P[PDENSE] == 0.0 and 2 * (C[CHCOUNT] + room) > HK.shape[0]))


@njit(cache=True)
def lockstep(tx, ox, sx, gx, ty, oy, sy, gy, kind, params, boxes, stats, ctl, hist, max_rounds):
    """Both searchers on the lockstep schedule with lag D = ctl[LS_LAG] for at most
    ``max_rounds`` rounds (resumed where it stopped when called again).

    In round r a side first takes in the other's batch of round r − D (the other's nodes
    of that round, their g as of the end of that round: ``gx``/``gy``, kept here); a side
    that takes in the other's last batch stops before its round r (STOPPED). With meeting
    "best" (ctl[LS_MROUNDS] = p ≥ 0, a percentage) a meeting does not end a side: it stops
    before round r once r > m + max(D − 1, ⌈p · m / 100⌉), m the earliest first meeting it
    knows of (its own, or the other's taken in with that round's batch) (FINISHED). Otherwise it ends in a round as
    :func:`run_round` says. ``hist``: (2, LS_HISTORY) node counts after each round.
    Returns RUNNING while a side runs, SOLVED when both have ended, NEED_ROOM before a
    round that might not fit. ``stats``: rounds, batches, batch nodes (updated)."""
    I1, S1, F1, C1, P1, R1, G1, HK1, HV1, BP1, H1 = _borrow_tree(tx)
    B1, OI1, OC1, OG1, CELLS1, OWN_MAX1, OCNT1, OSCR1, SUB1 = _borrow_opp(ox)
    I2, S2, F2, C2, P2, R2, G2, HK2, HV2, BP2, H2 = _borrow_tree(ty)
    B2, OI2, OC2, OG2, CELLS2, OWN_MAX2, OCNT2, OSCR2, SUB2 = _borrow_opp(oy)
    params, boxes, sx, sy, stats = _borrow(params), _borrow(boxes), _borrow(sx), _borrow(sy), _borrow(stats)
    gx, gy, ctl, hist = _borrow(gx), _borrow(gy), _borrow(ctl), _borrow(hist)
    step = np.int64(P1[PSTEP])
    room = 6 * np.int64(P1[PK5]) + 1  # a round's nodes; batch 0 carries the root besides
    lag, extra = ctl[LS_LAG], ctl[LS_MROUNDS]
    NH = hist.shape[1]
    work, cl, stack = _scratch()
    for _ in range(max_rounds):
        if ctl[LS_SIDE] >= 0 and ctl[LS_SIDE + 3] >= 0:
            return SOLVED, SOLVED
        if (_no_room(I1, C1, P1, HK1, BP1, OC1, OCNT1, SUB1, room)
                or _no_room(I2, C2, P2, HK2, BP2, OC2, OCNT2, SUB2, room)):
            return NEED_ROOM, NEED_ROOM
        r = ctl[LS_ROUND]
        for side in range(2):
            me, peer = LS_SIDE + 3 * side, LS_SIDE + 3 * (1 - side)
            if ctl[me] >= 0:
                continue
            if side == 0:
                I, S, F, C, P, R, G, HK, HV, BP, H = I1, S1, F1, C1, P1, R1, G1, HK1, HV1, BP1, H1
                B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = B1, OI1, OC1, OG1, CELLS1, OWN_MAX1, OCNT1, OSCR1, SUB1
                J, JG, JCNT, GS, scratch = I2, gy, OCNT2, gx, sx
            else:
                I, S, F, C, P, R, G, HK, HV, BP, H = I2, S2, F2, C2, P2, R2, G2, HK2, HV2, BP2, H2
                B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = B2, OI2, OC2, OG2, CELLS2, OWN_MAX2, OCNT2, OSCR2, SUB2
                J, JG, JCNT, GS, scratch = I1, gx, OCNT1, gy, sy
            outcome = RUNNING
            j = r - lag
            if j >= 0:  # take in the other side's batch of round r − D
                first = hist[1 - side, (j - 1) % NH] if j > 0 else 0
                _receive(I, F, C, P, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, SUB, J, JG, first,
                         hist[1 - side, j % NH])
                if ctl[peer] >= 0 and ctl[peer + 2] == j:
                    outcome = STOPPED
            if outcome == RUNNING and extra >= 0:
                m = OCNT[OFIRST]
                theirs = JCNT[OFIRST]
                if theirs >= 0 and theirs <= j and (m < 0 or theirs < m):
                    m = theirs
                if m >= 0 and r > m + max(lag - 1, (m * extra + 99) // 100):
                    outcome = FINISHED
            if outcome != RUNNING:  # its last batch (round r) has no nodes
                ctl[me], ctl[me + 2] = outcome, r
                hist[side, r % NH] = C[CN]
                continue
            before = C[CN]
            outcome = _run_round(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
                                 kind, params, boxes, scratch, work, cl, stack)
            n = C[CN]
            for i in range(before, n):  # the g its batch carries
                GS[i] = step * I[i, DEPTH]
            ctl[me + 1] = r + 1
            stats[1] += 1
            stats[2] += n - (hist[side, (r - 1) % NH] if r > 0 else 0)  # batch 0 has the root
            hist[side, r % NH] = n
            if outcome != RUNNING:
                ctl[me], ctl[me + 2] = outcome, r
        ctl[LS_ROUND] = r + 1
        stats[0] = max(ctl[LS_SIDE + 1], ctl[LS_SIDE + 4])
    return RUNNING, RUNNING


# --- the sequential search ------------------------------------------------------------------

@njit(cache=True)
def _borrow_tree(t):
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    return (_borrow(I), _borrow(S), _borrow(F), _borrow(C), _borrow(P), _borrow(R), _borrow(G),
            _borrow(HK), _borrow(HV), _borrow(BP), _borrow(H))


@njit(cache=True)
def _borrow_opp(opp):
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    return (_borrow(B), _borrow(OI), _borrow(OC), _borrow(OG), _borrow(CELLS), _borrow(OWN_MAX),
            _borrow(OCNT), _borrow(OSCR), _borrow(SUB))


@njit(cache=True)
def init_root(t, kind, params, boxes, opp):
    """Store the root (node 0) with its heuristic and clearance."""
    I, S, F, C, P, R, G, HK, HV, BP, H = t
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = opp
    x, y, z = np.int64(P[PRX]), np.int64(P[PRY]), np.int64(P[PRZ])
    if P[PFIXED] != 0.0:
        rules(P, R, x, y, z)
    h = _node_heuristic(P, H, OI, OC, OG, CELLS, OCNT, OSCR, SUB, x, y, z, -1)
    n = _add_node(I, S, F, C, P, G, HK, HV, BP, x, y, z, NO_NODE, 0, h)
    if P[PBI] != 0.0:
        _record_opposite(I, P, B, OI, CELLS, OWN_MAX, OCNT, OSCR, n)
    F[n, FCLEAR] = clearance(kind, params, boxes, float(x), float(y), float(z))


@njit(cache=True)
def run_search(t, kind, params, boxes, opp, scratch, max_expansions):
    """The sequential A* loop for at most ``max_expansions`` expansions: SOLVED (C[CFINAL]
    the final node), NO_PATH, NODE_LIMIT, RUNNING (the budget ran out) or NEED_ROOM (before
    an expansion that might not fit)."""
    I, S, F, C, P, R, G, HK, HV, BP, H = _borrow_tree(t)
    B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB = _borrow_opp(opp)
    params, boxes, scratch = _borrow(params), _borrow(boxes), _borrow(scratch)
    maxn = np.int64(P[PMAXN])
    work, cl, stack = _scratch()
    for _ in range(max_expansions):
        if (C[CN] + 6 > I.shape[0] or (C[CNBLOCKS] + 6) * BLOCK > BP.shape[0]
                or (P[PDENSE] == 0.0 and 2 * (C[CHCOUNT] + 6) > HK.shape[0])):
            return NEED_ROOM
        node = _pop_best(I, S, F, C, P, OI, CELLS, OCNT)
        if node < 0:
            return NO_PATH
        if _reaches_target(I, F, P, kind, params, boxes, node, stack):
            C[CFINAL] = node
            return SOLVED
        _expand(I, S, F, C, P, R, G, HK, HV, BP, H, B, OI, OC, OG, CELLS, OWN_MAX, OCNT, OSCR, SUB,
                kind, params, boxes, node, scratch, work, cl, stack)
        if C[CGEN] >= maxn:
            return NODE_LIMIT
    return RUNNING


@njit(cache=True)
def path_to_root(I, n):
    """Coordinates from node n back to the root, (depth + 1, 3)."""
    out = np.empty((I[n, DEPTH] + 1, 3), dtype=np.int64)
    k = 0
    while n != NO_NODE:
        out[k, 0], out[k, 1], out[k, 2] = I[n, IX], I[n, IY], I[n, IZ]
        n = I[n, PARENT]
        k += 1
    return out[:k]
