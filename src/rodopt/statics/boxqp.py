r"""Box-constrained quadratic programs: Newton's model of projected Newton on ``k0``.

:func:`box_qp` minimises ``g.d + d.H.d/2`` over ``lo <= d <= hi`` (``H`` dense,
N up to a few hundred, indefinite allowed); :func:`box_qp_cut` adds one linear inequality, the
linearised stability limit of :mod:`rodopt.statics.limit`.
"""

import numpy as np

__all__ = ["box_qp", "box_qp_cut", "EIG_FLOOR", "RAW_QP_ITERATIONS"]

#: Least eigenvalue of the Newton model, relative to the largest.
EIG_FLOOR = 1e-8
#: Primal-dual active-set iterations on Newton's model itself before :func:`box_qp`
#: turns to the convexified model. On the battery's rest-bounded problems up to N = 100
#: (3,328 calls on indefinite models) the sets settled with a positive-definite free
#: block in 398 calls, 370 of them within 10 iterations; 423 ran to the 40-iteration
#: limit without settling (O(N^3) each: 2.7 ms at N = 100).
RAW_QP_ITERATIONS = 15
#: Multiplier search of :func:`box_qp_cut`: iterations, and the relative accuracy of
#: ``a . d = b`` (on the safe side of the cut).
CUT_ITERATIONS = 40
CUT_RTOL = 1e-6
#: Primal-dual active-set iterations of :func:`box_qp_cut` on the box and the cut
#: together before the multiplier search takes over.
CUT_SETS_ITERATIONS = 20


def _convexified(H):
    """``H`` itself when its eigenvalues are at least :data:`EIG_FLOOR` of the
    largest, else ``V max(|Lambda|, floor) V^T``: a positive-definite model that
    keeps the scale of every direction (steps along weakly curved ones are not
    shrunk as by a uniform shift), its condition number at most ``1/EIG_FLOOR``
    (the rest-curvature modes the shape hardly sees stay put)."""
    top = float(np.max(np.abs(np.diag(H)), initial=0.0)) or 1.0
    try:
        np.linalg.cholesky(H - EIG_FLOOR * top * np.eye(H.shape[0]))
        return H
    except np.linalg.LinAlgError:
        pass
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    top = float(np.max(np.abs(lam), initial=0.0)) or 1.0
    lam = np.maximum(np.abs(lam), EIG_FLOOR * top)
    return (V * lam) @ V.T


def box_qp(H, g, lo, hi, *, max_iter=40):
    """Minimiser of ``g.d + d.H.d/2`` over ``lo <= d <= hi`` (``lo <= 0 <= hi``).

    Primal-dual active sets (Hintermueller, Ito and Kunisch, *SIAM J. Optim.* 13,
    2002): from the multiplier estimate ``nu = -(H d + g)`` the entries with
    ``d + nu / h_ii`` beyond a bound are fixed on it, the others solve the
    reduced system; stops when the sets repeat. First on ``H`` itself (accepted
    when the free block is positive definite; at most :data:`RAW_QP_ITERATIONS`
    iterations whatever ``max_iter``); else on the positive-definite
    :func:`_convexified` ``H``, and when the sets do not settle within
    ``max_iter`` (they can cycle), a primal active-set method finishes
    (:func:`_primal_active_set`, which cannot cycle), from the last face or the
    vertex the gradient points to, whichever is lower, and should it not end,
    gradient projection with subspace Newton steps (:func:`_gradient_projection_qp`).

    Returns
    -------
    d : ndarray
    model : float
        ``g.d + d.H.d/2`` (<= 0), of the convexified ``H`` when the model was convexified.
    converged : bool
        Whether the active sets settled (else the fallback's answer).
    """
    d, model, converged, _, _ = _box_qp(H, g, lo, hi, max_iter)
    return d, model, converged


def _box_qp(H, g, lo, hi, max_iter=40, convex=False, sets=None):
    """:func:`box_qp` from the active ``sets`` of a QP like it (:func:`_active_sets`), if
    given: ``(d, model, converged, made, sets)``, ``made`` the convexified model when it
    made one (else None), ``sets`` those the active sets ended with. ``convex=True`` says
    ``H`` is positive definite already (the free block then needs no test)."""
    warm = sets is not None
    # Newton's model itself first: when the active sets settle with a positive-definite
    # free block, that is a local minimiser of the model and the outer iteration keeps
    # its quadratic convergence (an indefinite H often curves only along held entries)
    d, free, converged, cycled, sets = _active_sets(H, g, lo, hi,
                                                    min(max_iter, RAW_QP_ITERATIONS), sets)
    if converged and not convex:
        try:
            np.linalg.cholesky(H[np.ix_(free, free)])
        except np.linalg.LinAlgError:
            converged = False
    made = None
    if not converged:
        M = _convexified(H)
        made = None if M is H else M
        if made is not None or not cycled or warm:
            # (on H itself again, from the start, only when the first run ran out of
            # iterations or started warm: a cycle or a singular block would repeat exactly)
            d, free, converged, _, sets = _active_sets(M, g, lo, hi, max_iter)
        H = M
        if not converged:
            # from the better of the last face and the vertex the gradient points to
            # (optima with most entries held are reached from there in a few releases)
            vertex = np.where(g > 0, lo, hi)
            held = np.isfinite(vertex)
            vertex = np.where(held, vertex, 0.0)
            if _model(H, g, vertex) < _model(H, g, d):
                d, free = vertex, ~held
            d, converged = _primal_active_set(H, g, lo, hi, d, free, 4 * g.size + 10)
        if not converged:
            d = _gradient_projection_qp(H, g, lo, hi, d)
    model = float(g @ d + 0.5 * d @ H @ d)
    if not model < 0.0:
        d, model = np.zeros_like(g), 0.0
    return d, model, converged, made, sets


def _model(H, g, d):
    return float(g @ d + 0.5 * d @ (H @ d))


def _active_sets(H, g, lo, hi, max_iter, sets=None):
    """Primal-dual active-set iterations: ``(d, free, settled, cycled, sets)``; ``cycled``
    when they stopped on a repeated set or a singular block (more iterations would not
    help); ``sets`` the last ``(up, lw)`` held on the upper and lower bounds, the start
    of a QP like it (given as ``sets``, the first iterate is their face)."""
    scale = np.maximum(np.abs(np.diag(H)), 1e-300)
    up = lw = None
    free = np.ones(g.size, dtype=bool)
    seen = set()
    if sets is None:
        d = np.clip(-g / scale, lo, hi)
    else:
        up, lw = sets
        seen.add(up.tobytes() + lw.tobytes())
        free, d = _face(H, g, lo, hi, up, lw)
        if d is None:
            return np.zeros_like(g), free, False, True, sets
    for _ in range(max_iter):
        nu = -(H @ d + g)
        trial = d + nu / scale
        new_up, new_lw = trial > hi, trial < lo
        if up is not None and np.array_equal(new_up, up) and np.array_equal(new_lw, lw):
            return d, free, True, False, (up, lw)
        # the next sets depend on these alone: sets seen before (not the last) are a cycle
        key = new_up.tobytes() + new_lw.tobytes()
        if key in seen:
            return np.clip(d, lo, hi), free, False, True, (up, lw)
        seen.add(key)
        up, lw = new_up, new_lw
        free, face = _face(H, g, lo, hi, up, lw)
        if face is None:
            return np.clip(d, lo, hi), free, False, True, (up, lw)
        d = face
    return np.clip(d, lo, hi), free, False, False, (up, lw)


def _face(H, g, lo, hi, up, lw):
    """The model's minimiser with ``up`` / ``lw`` held on their bounds: ``(free, d)``,
    ``d`` None when the free block is singular."""
    free = ~(up | lw)
    d = np.where(up, hi, np.where(lw, lo, 0.0))
    if free.any():
        rhs = -g[free] - H[np.ix_(free, ~free)] @ d[~free]
        try:
            d[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        except np.linalg.LinAlgError:
            return free, None
    return free, d


def _primal_active_set(H, g, lo, hi, d, free, max_iter):
    """Primal active-set method for ``H`` positive definite (Nocedal and Wright,
    *Numerical Optimization*, algorithm 16.3, on bounds), from the primal-dual
    iterate ``d`` whose entries off ``free`` are on a bound: the minimiser on the
    current face, or the step to the first bound it crosses (which joins the
    face); at a face's minimiser the held entry whose multiplier has the wrong sign
    most is released. The model decreases at every step that moves, so no face
    repeats: it ends (zero-length steps at degenerate vertices aside, which
    ``max_iter`` bounds), where primal-dual active sets can cycle (indefinite or
    far from an M-matrix). Returns ``(d, settled)``."""
    at_hi = ~free & (d >= hi)
    at_lo = ~free & ~at_hi & (d <= lo)
    d = np.where(at_hi, hi, np.where(at_lo, lo, np.clip(d, lo, hi)))
    scale = float(np.max(np.abs(g), initial=0.0)) + float(np.max(np.abs(np.diag(H)), initial=0.0))
    at_minimum = False
    for _ in range(max_iter):
        grad = g + H @ d
        if at_minimum:
            # at a lower bound the minimum needs grad >= 0, at an upper one grad <= 0
            wrong = np.where(at_lo, -grad, np.where(at_hi, grad, 0.0))
            j = int(np.argmax(wrong))
            if not wrong[j] > 1e-13 * scale * (1.0 + float(np.max(np.abs(d), initial=0.0))):
                return d, True
            at_lo[j] = at_hi[j] = False
            at_minimum = False
            continue
        free = ~(at_hi | at_lo)
        step = np.zeros_like(g)
        if free.any():
            try:
                step[free] = np.linalg.solve(H[np.ix_(free, free)], -grad[free])
            except np.linalg.LinAlgError:
                return d, False
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step > 0, (hi - d) / step, np.where(step < 0, (lo - d) / step, np.inf))
        room = np.where(free, np.maximum(room, 0.0), np.inf)
        j = int(np.argmin(room))
        if room[j] >= 1.0:
            d = d + step
            at_minimum = True
            continue
        d = d + room[j] * step
        if step[j] > 0:
            at_hi[j], d[j] = True, hi[j]
        else:
            at_lo[j], d[j] = True, lo[j]
    return d, False


def _gradient_projection_qp(H, g, lo, hi, d, max_iter=50):
    """The fallback of :func:`box_qp` (``H`` positive definite), after More and
    Toraldo (*SIAM J. Optim.* 1, 1991): a projected-gradient (Cauchy) step that
    always lowers the model, then Newton on the entries off their bounds with a
    projected search; monotone, stops when the projected gradient vanishes
    (``1e-10`` of ``|g|``)."""
    value = _model(H, g, d)
    if value > 0.0:
        d, value = np.zeros_like(g), 0.0
    tol = 1e-10 * float(np.max(np.abs(g), initial=0.0))
    for _ in range(max_iter):
        grad = g + H @ d
        if not float(np.max(np.abs(d - np.clip(d - grad, lo, hi)), initial=0.0)) > tol:
            break
        curv = float(grad @ (H @ grad))
        t = float(grad @ grad) / curv if curv > 0 else 1.0
        for _ in range(60):
            trial = np.clip(d - t * grad, lo, hi)
            t_value = _model(H, g, trial)
            if t_value <= value + 1e-4 * float(grad @ (trial - d)):
                break
            t *= 0.5
        else:
            break
        d, value = trial, t_value
        free = (d > lo) & (d < hi)
        if free.any():
            grad = g + H @ d
            step = np.linalg.solve(H[np.ix_(free, free)], -grad[free])
            alpha = 1.0
            while alpha > 1e-12:
                trial = d.copy()
                trial[free] = np.clip(d[free] + alpha * step, lo[free], hi[free])
                t_value = _model(H, g, trial)
                if t_value <= value:
                    d, value = trial, t_value
                    break
                alpha *= 0.5
    return d


def box_qp_cut(H, g, lo, hi, a, b):
    """Minimiser of ``g.d + d.H.d/2`` over ``lo <= d <= hi`` and ``a.d >= b``.

    When the box QP's step violates the cut, the QP is solved on the positive-definite
    :func:`_convexified` model by primal-dual active sets on the box and the cut together
    (:func:`_active_sets_cut`); where those do not settle, the multiplier ``eta >= 0`` of
    the cut is found by a safeguarded secant search (Illinois) on ``a . d(eta) - b``,
    ``d(eta)`` the box QP's minimiser for the gradient ``g - eta a`` (``a . d(eta)`` does
    not decrease with ``eta``), within ``CUT_ITERATIONS`` (else its last bracket end, on
    the safe side of the cut).

    Parameters
    ----------
    H : ndarray, shape (N, N)
    g, lo, hi, a : ndarray, shape (N,)
    b : float

    Returns
    -------
    d : ndarray
    model : float
        ``g.d + d.H.d/2`` of ``H`` as given; when the box QP's own step meets the cut
        (``eta = 0``), that QP's value (:func:`box_qp`: of the convexified ``H`` if it was).
    eta : float
        The cut's multiplier (0 when the box QP's step meets it).
    met : bool
        Whether ``a.d >= b`` to ``CUT_RTOL`` of the terms' scale (False, and ``d = 0``,
        when no point of the box meets the cut).
    """
    d, model, _, made, sets = _box_qp(H, g, lo, hi)

    def tolerance(step):
        # rounding of a.d at this step's scale: |f| below it counts as on the cut
        return CUT_RTOL * (abs(b) + float(np.abs(a) @ np.abs(step)))

    if a @ d >= b - tolerance(d):
        return d, model, 0.0, True
    # the most a.d can be over the box (O(N)): a cut beyond it cannot be met
    with np.errstate(invalid="ignore"):
        reach = np.where(a > 0, a * hi, np.where(a < 0, a * lo, 0.0))
    top = float(np.sum(reach))
    if not top >= b - CUT_RTOL * (abs(b) + float(np.sum(np.abs(reach)))):
        return np.zeros_like(g), 0.0, 0.0, False
    M = _convexified(H) if made is None else made

    last = [None]          # the active sets of the last multiplier: the next one's start

    def at(eta):
        step, _, _, _, last[0] = _box_qp(M, g - eta * a, lo, hi, convex=True, sets=last[0])
        return float(a @ step) - b, step

    def answer(step, eta):
        model = _model(H, g, step)
        if not model < 0.0 and b <= 0.0:
            return np.zeros_like(g), 0.0, eta, True     # (d = 0 is feasible and no worse)
        return step, model, eta, True

    # the box and the cut in one primal-dual active-set iteration on M, from the box QP's
    # sets (the cut active: it may let go of it), else from every entry free (a start at a
    # vertex leaves no entry to move the cut); the multiplier search below when neither
    # settles
    direct = _active_sets_cut(M, g, lo, hi, a, b, sets, tolerance)
    if direct is None and sets is not None and (sets[0] | sets[1]).any():
        direct = _active_sets_cut(M, g, lo, hi, a, b, None, tolerance)
    if direct is not None:
        return answer(*direct)
    # (the first QP again only when it was solved on H and H had to be convexified)
    f0, d0 = (float(a @ d) - b, d) if M is H or made is not None else at(0.0)
    if f0 >= -tolerance(d0):
        return answer(d0, 0.0)
    # a first multiplier from the unconstrained model, then growth to a bracket
    scale = float(a @ np.linalg.solve(M, a))
    eta_hi = -f0 / scale if scale > 0 else 1.0
    eta_lo, f_lo = 0.0, f0
    f_hi, d_hi = at(eta_hi)
    for _ in range(60):
        if f_hi >= 0.0:
            break
        eta_lo, f_lo = eta_hi, f_hi
        eta_hi *= 4.0
        f_hi, d_hi = at(eta_hi)
    else:
        return d_hi, _model(H, g, d_hi), eta_hi, False
    # regula falsi (Illinois) on the piecewise-linear, non-decreasing a.d(eta) - b;
    # w_lo, w_hi are the (Illinois-halved) values the secant uses; a trial within the
    # tolerance of the cut on either side ends it
    w_lo, w_hi, side = f_lo, f_hi, 0
    for _ in range(CUT_ITERATIONS):
        if f_hi <= tolerance(d_hi):
            break
        eta = eta_hi - w_hi * (eta_hi - eta_lo) / (w_hi - w_lo)
        if not eta_lo < eta < eta_hi:
            eta = 0.5 * (eta_lo + eta_hi)
        f, step = at(eta)
        if abs(f) <= tolerance(step):
            return answer(step, eta)
        if f >= 0.0:
            eta_hi, f_hi, w_hi, d_hi = eta, f, f, step
            w_lo = 0.5 * w_lo if side == 1 else w_lo
            side = 1
        else:
            eta_lo, w_lo = eta, f
            w_hi = 0.5 * w_hi if side == -1 else w_hi
            side = -1
    return answer(d_hi, eta_hi)


def _active_sets_cut(M, g, lo, hi, a, b, sets, tolerance, max_iter=CUT_SETS_ITERATIONS):
    """Primal-dual active sets on ``lo <= d <= hi`` and ``a.d >= b`` together (``M``
    positive definite), from the box sets ``sets`` with the cut active: on each face the
    minimiser with the cut as an equality is ``x + eta y`` (``M_ff [x y] = [-g_f - M_fh d_h,
    a_f]``, one factorisation), ``eta`` the multiplier that puts it on the cut; the bounds'
    sets follow from ``nu = -(M d + g - eta a)`` as in :func:`_active_sets`, the cut stays
    active while ``eta > 0`` and becomes so when ``a.d < b``. ``sets`` None: every entry
    free. ``(d, eta)`` when the sets settle (a KKT point: the minimiser, ``M`` being
    positive definite); None when they cycle, a face is singular, the cut is active on a
    face whose free entries it does not see (none free, or ``a`` zero on them), or
    ``max_iter`` runs out."""
    scale = np.maximum(np.abs(np.diag(M)), 1e-300)
    up, lw = (np.zeros(g.size, dtype=bool),) * 2 if sets is None else sets
    active, seen = True, set()
    for _ in range(max_iter):
        free = ~(up | lw)
        d = np.where(up, hi, np.where(lw, lo, 0.0))
        rest = b - float(a[~free] @ d[~free])
        eta = 0.0
        if free.any():
            rhs = np.column_stack((-g[free] - M[np.ix_(free, ~free)] @ d[~free], a[free]))
            try:
                x, y = np.linalg.solve(M[np.ix_(free, free)], rhs).T
            except np.linalg.LinAlgError:
                return None
            if active:
                slope = float(a[free] @ y)
                if not slope > 0.0:
                    return None      # (no free entry moves the cut: no multiplier puts d on it)
                eta = (rest - float(a[free] @ x)) / slope
                x = x + eta * y
            d[free] = x
        elif active:
            return None
        nu = -(M @ d + g - eta * a)
        trial = d + nu / scale
        new_up, new_lw = trial > hi, trial < lo
        new_active = bool(eta > 0.0 if active else float(a @ d) - b < -tolerance(d))
        if (np.array_equal(new_up, up) and np.array_equal(new_lw, lw)
                and new_active == active):
            return np.clip(d, lo, hi), eta
        key = new_up.tobytes() + new_lw.tobytes() + bytes([new_active])
        if key in seen:
            return None
        seen.add(key)
        up, lw, active = new_up, new_lw, new_active
    return None
