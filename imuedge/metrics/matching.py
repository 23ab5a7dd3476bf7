"""One-to-one correspondence of two boundary maps, as the BSDS benchmark's ``correspondPixels``.

The original (``match.cc``) turns the matching into an assignment problem and solves it with
Goldberg's CSA. Two pixels may correspond when their distance is at most ``max_dist`` times the
image diagonal; a pixel left alone costs the outlier weight. With integer costs
``w = rint(100·d)`` and ``ow = ceil(100·oc)`` (``oc = outlier_cost · max_dist · diagonal``) the
original minimises

    Σ_matched w  +  ow · (n1 + n2 − |M|)

over the matchable pixels (those with a partner in range). CSA is given only six random outlier
edges per node (and a time-seeded generator), so its answer varies from run to run by about 1e-4
in F; here the optimum of the objective is computed exactly and deterministically, by one of two
solvers that reach the same optimal value (they may pick different matchings among equally good
ones, which moves cntP, a union over annotators, by a few pixels):

* ``"numba"`` (the fast one): rows are the pixels of the map with fewer matchable pixels, each
  with a private outlier column of cost ``ow``; Jonker–Volgenant's augmenting row reduction, then
  a shortest augmenting path per row still free (Dijkstra with a binary heap), so each search only
  touches the pixels it reaches.
* ``"scipy"`` (the reference): the augmented square graph of the notes solved by
  :func:`scipy.sparse.csgraph.min_weight_full_bipartite_matching` (LAPJVsp): left = map-1 nodes
  + one outlier node per map-2 node, right = map-2 nodes + one outlier node per map-1 node,
  outlier edges and the transposed outlier–outlier edges at ``ow``.

Both objectives equal the one above up to a constant, so both give a minimum-cost matching of it.
"""

from __future__ import annotations

import math
import threading
from functools import lru_cache

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import min_weight_full_bipartite_matching

try:  # numba is the fast path; without it the scipy solver gives the same optimum, slower.
    import numba
except ImportError:  # pragma: no cover - exercised only on installs without numba
    numba = None

#: Costs are distances times this, rounded, as in ``match.cc`` (CSA needs integer weights).
COST_MULTIPLIER = 100
#: The benchmark's defaults: tolerance as a fraction of the diagonal, outlier cost in tolerances.
DEFAULT_MAX_DIST = 0.0075
DEFAULT_OUTLIER_COST = 100.0
SOLVERS = ("auto", "numba", "scipy")


def match_radius(shape: tuple[int, int], max_dist: float = DEFAULT_MAX_DIST) -> float:
    """Matching tolerance in pixels: ``max_dist · √(rows² + cols²)`` (4.34 px at 481 × 321)."""
    rows, cols = shape
    return max_dist * math.sqrt(rows * rows + cols * cols)


def outlier_weight(
    shape: tuple[int, int], max_dist: float = DEFAULT_MAX_DIST, outlier_cost: float = DEFAULT_OUTLIER_COST
) -> int:
    """Integer cost of an unmatched pixel, ``ceil(100 · outlier_cost · max_dist · diagonal)`` (43371 at 481 × 321)."""
    rows, cols = shape
    oc = outlier_cost * max_dist * math.sqrt(rows * rows + cols * cols)
    return int(math.ceil(oc * COST_MULTIPLIER))


@lru_cache(maxsize=16)
def disc_offsets(radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer offsets ``(dy, dx)`` with ``dy² + dx² ≤ radius²`` and their costs ``rint(100·√(dy²+dx²))``.

    Returns:
        ``(dy, dx, cost)``, each of shape ``(n,)`` (int64), ordered by cost so that searches try the
        nearest partners first (61 offsets for a 4.34 px radius).
    """
    reach = int(math.ceil(radius))
    dy, dx = np.mgrid[-reach : reach + 1, -reach : reach + 1]
    dy, dx = dy.ravel(), dx.ravel()
    inside = (dy * dy + dx * dx).astype(np.float64) <= radius * radius
    dy, dx = dy[inside], dx[inside]
    cost = np.rint(np.sqrt((dy * dy + dx * dx).astype(np.float64)) * COST_MULTIPLIER).astype(np.int64)
    order = np.argsort(cost, kind="stable")
    out = (dy[order].astype(np.int64), dx[order].astype(np.int64), cost[order])
    for array in out:
        array.setflags(write=False)
    return out


def dilate_disc(bmap: np.ndarray, offsets: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Pixels within the tolerance disc of a boundary map: ``(H, W)`` bool (OpenCV dilation)."""
    dy, dx, _ = offsets
    reach = int(np.abs(dy).max(initial=0))
    element = np.zeros((2 * reach + 1, 2 * reach + 1), dtype=np.uint8)
    element[dy + reach, dx + reach] = 1  # the disc is symmetric, so no reflection is needed
    return cv2.dilate(np.asarray(bmap, dtype=np.uint8), element, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0


def pixel_coordinates(bmap: np.ndarray) -> np.ndarray:
    """``(n, 2)`` int64 row-major ``(y, x)`` of the set pixels of a 2-D map: ``np.argwhere``, about 5 × faster.

    Examples:
        >>> pixel_coordinates(np.array([[0, 1], [1, 1]], bool)).tolist()
        [[0, 1], [1, 0], [1, 1]]
    """
    flat = np.flatnonzero(bmap)
    coordinates = np.empty((flat.size, 2), dtype=np.int64)
    np.divmod(flat, bmap.shape[1], out=(coordinates[:, 0], coordinates[:, 1]))
    return coordinates


def resolve_solver(solver: str) -> str:
    """Map ``"auto"`` to ``"numba"`` when numba imports, else to ``"scipy"``; validate the name."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    if solver == "auto":
        return "numba" if numba is not None else "scipy"
    if solver == "numba" and numba is None:
        raise ImportError("solver 'numba' needs the numba package; install it or use solver='scipy'")
    return solver


# --------------------------------------------------------------------------------------------
# Candidate edges
# --------------------------------------------------------------------------------------------


def candidate_edges(
    rows_yx: np.ndarray, col_label: np.ndarray, offsets: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs within the tolerance between row pixels and the pixels of a labelled column map.

    Args:
        rows_yx: ``(n_rows, 2)`` integer coordinates of the row pixels.
        col_label: ``(H, W)`` int array, the column node id at each column pixel and -1 elsewhere.
        offsets: :func:`disc_offsets` of the tolerance.

    Returns:
        ``(row, col, cost)`` int64 arrays of shape ``(n_edges,)``.
    """
    height, width = col_label.shape
    dy, dx, cost = offsets
    ys = rows_yx[:, 0:1] + dy[None, :]
    xs = rows_yx[:, 1:2] + dx[None, :]
    inside = (ys >= 0) & (ys < height) & (xs >= 0) & (xs < width)
    label = np.full(ys.shape, -1, dtype=np.int64)
    label[inside] = col_label[ys[inside], xs[inside]]
    row, which = np.nonzero(label >= 0)
    return row.astype(np.int64), label[row, which], cost[which]


# --------------------------------------------------------------------------------------------
# Reference solver: augmented square graph + LAPJVsp
# --------------------------------------------------------------------------------------------


def _solve_scipy(
    n_rows: int, n_cols: int, row: np.ndarray, col: np.ndarray, cost: np.ndarray, ow: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exact optimum on the augmented square graph; returns ``(row_partner, col_partner)`` (-1: unmatched)."""
    row_partner = np.full(n_rows, -1, dtype=np.int64)
    col_partner = np.full(n_cols, -1, dtype=np.int64)
    if row.size == 0:
        return row_partner, col_partner
    # Only matchable nodes enter the graph, as in match.cc; the others are outliers whatever happens.
    used_r = np.unique(row)
    used_c = np.unique(col)
    r = np.searchsorted(used_r, row)
    c = np.searchsorted(used_c, col)
    n1, n2 = used_r.size, used_c.size
    left = np.concatenate([r, np.arange(n1), n1 + np.arange(n2), n1 + c])
    right = np.concatenate([c, n2 + np.arange(n1), np.arange(n2), n2 + r])
    # +1 keeps every weight non-zero (scipy drops explicit zeros); it adds the same n1 + n2 to
    # every perfect matching, so the optimum is unchanged.
    weight = np.concatenate([cost, np.full(n1 + n2 + r.size, ow, dtype=np.int64)]).astype(np.float64) + 1.0
    graph = csr_matrix((weight, (left, right)), shape=(n1 + n2, n1 + n2))
    _, partner = min_weight_full_bipartite_matching(graph)
    real = partner[:n1] < n2
    row_partner[used_r[real]] = used_c[partner[:n1][real]]
    col_partner[row_partner[row_partner >= 0]] = np.nonzero(row_partner >= 0)[0]
    return row_partner, col_partner


# --------------------------------------------------------------------------------------------
# Fast solver: row-by-row shortest augmenting paths with a heap (numba)
# --------------------------------------------------------------------------------------------


def _heap_push(keys, vals, size, key, val):
    """Push ``(key, val)`` on the binary min-heap stored in ``keys[:size]``, ``vals[:size]``; return the new size."""
    pos = size
    while pos > 0:
        parent = (pos - 1) >> 1
        if keys[parent] <= key:
            break
        keys[pos] = keys[parent]
        vals[pos] = vals[parent]
        pos = parent
    keys[pos] = key
    vals[pos] = val
    return size + 1


def _heap_pop(keys, vals, size):
    """Pop the smallest entry; return ``(key, val, new_size)``."""
    top_key = keys[0]
    top_val = vals[0]
    size -= 1
    last_key = keys[size]
    last_val = vals[size]
    pos = 0
    while True:
        child = 2 * pos + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= last_key:
            break
        keys[pos] = keys[child]
        vals[pos] = vals[child]
        pos = child
    if size > 0:
        keys[pos] = last_key
        vals[pos] = last_val
    return top_key, top_val, size


def _solve_rows(ptr, cols, costs, n_cols, ow, row_partner, col_partner, nodes, flags, heap):
    """Minimum-cost assignment of every row to a real column or to its private outlier column.

    Column ``n_cols + r`` is row ``r``'s outlier (cost ``ow``). Jonker–Volgenant: an augmenting
    row reduction first, then for each row still free a Dijkstra on reduced costs ``c - v`` over the
    alternating tree until a free column is reached, the dual update ``v_j += d_j - δ`` on the
    scanned columns and the path flip. Only the columns a search touches are reset, so the work is
    local to the pixels it reaches.

    Args:
        ptr, cols, costs: CSR of the real edges, rows × columns (``ptr`` has ``n_rows + 1`` entries).
        n_cols: number of real columns.
        ow: outlier cost.
        row_partner, col_partner: output, the real partner of each row / column, -1 if unmatched.
        nodes, flags, heap: scratch buffers (int64 ≥ ``7·(n_rows + n_cols) + 4·n_rows``, bool ≥
            ``n_rows + n_cols``, int64 ≥ ``2·(n_edges + n_rows + 1)``), reused between calls so
            that no call pays for fresh memory.
    """
    n_rows = ptr.shape[0] - 1
    total = n_cols + n_rows
    inf = np.int64(1) << np.int64(60)
    v = nodes[0:total]  # column prices
    assigned_row = nodes[total : 2 * total]  # row holding each column
    dist = nodes[2 * total : 3 * total]
    via_row = nodes[3 * total : 4 * total]
    via_cost = nodes[4 * total : 5 * total]
    touched = nodes[5 * total : 6 * total]
    scanned = nodes[6 * total : 7 * total]
    base = 7 * total
    assigned_col = nodes[base : base + n_rows]  # column held by each row
    held_cost = nodes[base + n_rows : base + 2 * n_rows]  # cost of that edge
    free = nodes[base + 2 * n_rows : base + 3 * n_rows]
    later = nodes[base + 3 * n_rows : base + 4 * n_rows]
    done = flags[0:total]
    capacity = cols.shape[0] + n_rows + 1
    heap_keys = heap[0:capacity]
    heap_vals = heap[capacity : 2 * capacity]
    for j in range(total):
        v[j] = 0
        assigned_row[j] = -1
        dist[j] = inf
        done[j] = False
    for r in range(n_rows):
        assigned_col[r] = -1

    # Augmenting row reduction (the initial phase of Jonker & Volgenant, two passes): each free row
    # takes its cheapest column and lowers that column's price to its second-cheapest, displacing
    # the holder. Assigned rows stay dual-feasible, so the exact phase below starts from here.
    for r in range(n_rows):
        free[r] = r
    n_free = n_rows
    budget = n_rows  # immediate re-bids can turn into long price wars: cap them
    for _ in range(2):
        n_later = 0
        k = 0
        while k < n_free:
            i = free[k]
            k += 1
            best, second = inf, inf
            j1, j2 = -1, -1
            c1, c2 = np.int64(0), np.int64(0)
            for e in range(ptr[i], ptr[i + 1] + 1):
                if e < ptr[i + 1]:
                    j = cols[e]
                    c = costs[e]
                else:
                    j = n_cols + i
                    c = ow
                h = c - v[j]
                if h < second:
                    if h >= best:
                        second, j2, c2 = h, j, c
                    else:
                        second, j2, c2 = best, j1, c1
                        best, j1, c1 = h, j, c
            holder = assigned_row[j1]
            if j2 >= 0 and best < second:
                v[j1] -= second - best
            elif holder >= 0 and j2 >= 0:
                j1, c1 = j2, c2  # a tie: take the other column rather than fight over this one
                holder = assigned_row[j1]
            assigned_row[j1] = i
            assigned_col[i] = j1
            held_cost[i] = c1
            if holder >= 0:
                assigned_col[holder] = -1
                if best < second and budget > 0:
                    budget -= 1
                    k -= 1  # the price rose: the displaced row bids again at once
                    free[k] = holder
                else:
                    later[n_later] = holder
                    n_later += 1
        for a in range(n_later):
            free[a] = later[a]
        n_free = n_later

    for f in range(n_free):
        source = free[f]
        n_touched = 0
        n_scanned = 0
        size = 0
        # Edges of the source row (its real columns and its outlier column).
        for e in range(ptr[source], ptr[source + 1] + 1):
            if e < ptr[source + 1]:
                j = cols[e]
                c = costs[e]
            else:
                j = n_cols + source
                c = ow
            dj = c - v[j]
            if dj < dist[j]:
                if dist[j] == inf:
                    touched[n_touched] = j
                    n_touched += 1
                dist[j] = dj
                via_row[j] = source
                via_cost[j] = c
                size = _heap_push(heap_keys, heap_vals, size, dj, j)
        end = -1
        delta = np.int64(0)
        while size > 0:
            dj, j, size = _heap_pop(heap_keys, heap_vals, size)
            if done[j] or dj > dist[j]:
                continue  # stale heap entry
            done[j] = True
            scanned[n_scanned] = j
            n_scanned += 1
            i = assigned_row[j]
            if i < 0:
                end = j
                delta = dj
                break
            # Grow the tree through row i, which holds j on a tight edge: u_i = c_ij - v_j.
            ui = held_cost[i] - v[j]
            for e in range(ptr[i], ptr[i + 1] + 1):
                if e < ptr[i + 1]:
                    k = cols[e]
                    c = costs[e]
                else:
                    k = n_cols + i
                    c = ow
                if done[k]:
                    continue
                dk = dj + c - v[k] - ui
                if dk < dist[k]:
                    if dist[k] == inf:
                        touched[n_touched] = k
                        n_touched += 1
                    dist[k] = dk
                    via_row[k] = i
                    via_cost[k] = c
                    if dk == dj and assigned_row[k] < 0:
                        # A free column at the current (smallest) distance: nothing can beat it.
                        end = k
                        delta = dk
                        break
                    size = _heap_push(heap_keys, heap_vals, size, dk, k)
            if end >= 0:
                break
        # The private outlier column is always reachable, so a free column was found.
        for a in range(n_scanned):
            j = scanned[a]
            v[j] += dist[j] - delta
        j = end
        while True:
            i = via_row[j]
            nxt = assigned_col[i]
            assigned_row[j] = i
            assigned_col[i] = j
            held_cost[i] = via_cost[j]
            if i == source:
                break
            j = nxt
        for a in range(n_touched):
            j = touched[a]
            dist[j] = inf
            done[j] = False

    for r in range(n_rows):
        j = assigned_col[r]
        if j < n_cols:
            row_partner[r] = j
            col_partner[j] = r
        else:
            row_partner[r] = -1


def _match_grid(
    rows_yx, col_label, col_near, n_cols, dy, dx, offset_cost, ow, row_partner, col_partner, nodes, flags, edges
):
    """Build the CSR of candidate edges (as :func:`candidate_edges`) and solve it with :func:`_solve_rows`.

    ``col_near`` marks the pixels within the tolerance of some column pixel; the other rows have
    no edge, so their neighbourhoods are not searched. ``edges`` is an int64 scratch buffer of at
    least ``n_rows + 1 + 4·n_edges + 2·(n_rows + 1)`` entries, with ``n_edges`` bounded by
    ``n_off ×`` the rows that ``col_near`` marks.
    """
    height, width = col_label.shape
    n_rows = rows_yx.shape[0]
    n_off = dy.shape[0]
    n_near = 0
    for r in range(n_rows):
        if col_near[rows_yx[r, 0], rows_yx[r, 1]]:
            n_near += 1
    bound = n_near * n_off
    ptr = edges[0 : n_rows + 1]
    cols = edges[n_rows + 1 : n_rows + 1 + bound]
    costs = edges[n_rows + 1 + bound : n_rows + 1 + 2 * bound]
    ptr[0] = 0
    n_edges = 0
    for r in range(n_rows):
        y0 = rows_yx[r, 0]
        x0 = rows_yx[r, 1]
        if not col_near[y0, x0]:
            ptr[r + 1] = n_edges
            continue
        for o in range(n_off):
            y = y0 + dy[o]
            x = x0 + dx[o]
            if y < 0 or y >= height or x < 0 or x >= width:
                continue
            j = col_label[y, x]
            if j >= 0:
                cols[n_edges] = j
                costs[n_edges] = offset_cost[o]
                n_edges += 1
        ptr[r + 1] = n_edges
    heap = edges[n_rows + 1 + 2 * bound :]
    _solve_rows(ptr, cols[:n_edges], costs[:n_edges], n_cols, ow, row_partner, col_partner, nodes, flags, heap)


def _count_marked(mask, yx):
    """Number of the pixels ``yx`` (``(n, 2)``) that are set in ``mask``."""
    count = 0
    for a in range(yx.shape[0]):
        if mask[yx[a, 0], yx[a, 1]]:
            count += 1
    return count


if numba is not None:
    _count_marked = numba.njit(cache=True, nogil=True)(_count_marked)
    _heap_push = numba.njit(cache=True, nogil=True)(_heap_push)
    _heap_pop = numba.njit(cache=True, nogil=True)(_heap_pop)
    _solve_rows = numba.njit(cache=True, nogil=True)(_solve_rows)
    _match_grid = numba.njit(cache=True, nogil=True)(_match_grid)


class _Workspace(threading.local):
    """Scratch buffers of the numba solver, grown on demand and kept per thread."""

    def __init__(self) -> None:
        self.nodes = np.empty(0, dtype=np.int64)
        self.flags = np.empty(0, dtype=np.bool_)
        self.edges = np.empty(0, dtype=np.int64)

    def get(self, n_rows: int, n_cols: int, n_edges: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Buffers for a problem of ``n_rows × n_cols`` with at most ``n_edges`` real edges."""
        total = n_rows + n_cols
        need = (7 * total + 4 * n_rows, total, n_rows + 1 + 2 * n_edges + 2 * (n_edges + n_rows + 1))
        if self.nodes.size < need[0]:
            self.nodes = np.empty(int(need[0] * 1.25) + 64, dtype=np.int64)
        if self.flags.size < need[1]:
            self.flags = np.empty(int(need[1] * 1.25) + 64, dtype=np.bool_)
        if self.edges.size < need[2]:
            self.edges = np.empty(int(need[2] * 1.25) + 64, dtype=np.int64)
        return self.nodes, self.flags, self.edges


_WORKSPACE = _Workspace()


def _solve_numba(
    n_rows: int, n_cols: int, row: np.ndarray, col: np.ndarray, cost: np.ndarray, ow: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exact optimum by :func:`_solve_rows`; returns ``(row_partner, col_partner)`` (-1: unmatched)."""
    row_partner = np.full(n_rows, -1, dtype=np.int64)
    col_partner = np.full(n_cols, -1, dtype=np.int64)
    if row.size == 0:
        return row_partner, col_partner
    order = np.argsort(row, kind="stable")  # the solver reads the edges grouped by row
    ptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(row, minlength=n_rows), out=ptr[1:])
    nodes, flags, edges = _WORKSPACE.get(n_rows, n_cols, row.size)
    heap = edges[: 2 * (row.size + n_rows + 1)]
    _solve_rows(ptr, col[order], cost[order], n_cols, np.int64(ow), row_partner, col_partner, nodes, flags, heap)
    return row_partner, col_partner


def solve_assignment(
    n_rows: int,
    n_cols: int,
    row: np.ndarray,
    col: np.ndarray,
    cost: np.ndarray,
    ow: int,
    solver: str = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``Σ cost(matched) + ow · #unmatched`` over one-to-one matchings of a sparse bipartite graph.

    Args:
        n_rows, n_cols: sizes of the two sides.
        row, col, cost: ``(n_edges,)`` integer edge lists (costs ≥ 0 and below ``ow``).
        ow: cost of leaving a node unmatched.
        solver: ``"auto"``, ``"numba"`` or ``"scipy"`` (see the module docstring).

    Returns:
        ``(row_partner, col_partner)``: int64 arrays of shapes ``(n_rows,)`` and ``(n_cols,)``, the
        partner index or -1.
    """
    solver = resolve_solver(solver)
    row = np.asarray(row, dtype=np.int64)
    col = np.asarray(col, dtype=np.int64)
    cost = np.asarray(cost, dtype=np.int64)
    if solver == "numba":
        return _solve_numba(n_rows, n_cols, row, col, cost, ow)
    return _solve_scipy(n_rows, n_cols, row, col, cost, ow)


class PixelMatcher:
    """Matches machine maps against one reference map of fixed shape (one annotator, all thresholds).

    The reference side is prepared once: its pixel coordinates and a label image. Each call then
    puts the smaller of the two pixel sets on the rows, which keeps the shortest-path searches short.

    Args:
        reference: ``(H, W)`` boolean map (a ground-truth annotation's ``Boundaries``).
        max_dist: tolerance as a fraction of the image diagonal.
        outlier_cost: cost of an unmatched pixel in multiples of the tolerance.
        solver: ``"auto"``, ``"numba"`` or ``"scipy"``.
    """

    def __init__(
        self,
        reference: np.ndarray,
        max_dist: float = DEFAULT_MAX_DIST,
        outlier_cost: float = DEFAULT_OUTLIER_COST,
        solver: str = "auto",
    ) -> None:
        reference = np.asarray(reference, dtype=bool)
        if reference.ndim != 2:
            raise ValueError(f"reference must be a 2-D map, got shape {reference.shape}")
        self.shape = reference.shape
        self.solver = resolve_solver(solver)
        self.offsets = disc_offsets(match_radius(self.shape, max_dist))
        self.ow = outlier_weight(self.shape, max_dist, outlier_cost)
        self.ref_yx = pixel_coordinates(reference)
        self.ref_label = np.full(self.shape, -1, dtype=np.int64)
        self.ref_label[self.ref_yx[:, 0], self.ref_yx[:, 1]] = np.arange(len(self.ref_yx))
        self.n_ref = len(self.ref_yx)
        self.near = dilate_disc(reference, self.offsets)

    def match(
        self, pred_yx: np.ndarray, pred_label: np.ndarray | None = None, pred_near: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Match machine pixels against the reference.

        Args:
            pred_yx: ``(n, 2)`` coordinates of the machine pixels.
            pred_label: optional ``(H, W)`` int64 label image of ``pred_yx`` (node id, -1 elsewhere).
            pred_near: optional ``(H, W)`` bool map of the pixels within the tolerance of ``pred_yx``
                (:func:`dilate_disc`). Pass both when matching one machine map against several
                references, so they are built once.

        Returns:
            ``(pred_partner, ref_partner)``: int64 arrays of shapes ``(n,)`` and ``(n_ref,)``, the index of
            the partner in the other set or -1.
        """
        n_pred = len(pred_yx)
        if n_pred == 0 or self.n_ref == 0:
            return np.full(n_pred, -1, dtype=np.int64), np.full(self.n_ref, -1, dtype=np.int64)
        # The side with fewer matchable pixels goes on the rows: every row runs one search and the
        # rows left unmatched run the longest ones.
        if pred_near is None:
            bmap = np.zeros(self.shape, dtype=bool)
            bmap[pred_yx[:, 0], pred_yx[:, 1]] = True
            pred_near = dilate_disc(bmap, self.offsets)
        pred_yx = np.ascontiguousarray(pred_yx, dtype=np.int64)
        if numba is not None:
            matchable_pred = int(_count_marked(self.near, pred_yx))
            matchable_ref = int(_count_marked(pred_near, self.ref_yx))
        else:
            matchable_pred = int(np.count_nonzero(self.near[pred_yx[:, 0], pred_yx[:, 1]]))
            matchable_ref = int(np.count_nonzero(pred_near[self.ref_yx[:, 0], self.ref_yx[:, 1]]))
        if matchable_ref <= matchable_pred:
            if pred_label is None:
                pred_label = np.full(self.shape, -1, dtype=np.int64)
                pred_label[pred_yx[:, 0], pred_yx[:, 1]] = np.arange(n_pred)
            rows_yx, col_label, col_near, n_rows, n_cols = self.ref_yx, pred_label, pred_near, self.n_ref, n_pred
            near_rows = matchable_ref
        else:
            rows_yx, col_label, col_near, n_rows, n_cols = pred_yx, self.ref_label, self.near, n_pred, self.n_ref
            near_rows = matchable_pred
        if self.solver == "numba":
            row_partner = np.full(n_rows, -1, dtype=np.int64)
            col_partner = np.full(n_cols, -1, dtype=np.int64)
            dy, dx, cost = self.offsets
            nodes, flags, edges = _WORKSPACE.get(n_rows, n_cols, near_rows * len(dy))
            _match_grid(
                rows_yx,
                col_label,
                col_near,
                n_cols,
                dy,
                dx,
                cost,
                np.int64(self.ow),
                row_partner,
                col_partner,
                nodes,
                flags,
                edges,
            )
        else:
            row, col, cost = candidate_edges(rows_yx, col_label, self.offsets)
            row_partner, col_partner = _solve_scipy(n_rows, n_cols, row, col, cost, self.ow)
        if matchable_ref <= matchable_pred:
            return col_partner, row_partner
        return row_partner, col_partner


def correspond_pixels(
    bmap1: np.ndarray,
    bmap2: np.ndarray,
    max_dist: float = DEFAULT_MAX_DIST,
    outlier_cost: float = DEFAULT_OUTLIER_COST,
    solver: str = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one correspondence of two boundary maps (the benchmark's ``correspondPixels``).

    Args:
        bmap1: ``(H, W)`` machine boundary map (non-zero = boundary).
        bmap2: ``(H, W)`` reference boundary map.
        max_dist: tolerance as a fraction of the image diagonal (default 0.0075).
        outlier_cost: cost of an unmatched pixel in multiples of the tolerance (default 100).
        solver: ``"auto"``, ``"numba"`` or ``"scipy"``.

    Returns:
        ``(match1, match2)``: ``(H, W)`` boolean maps of the pixels of ``bmap1`` / ``bmap2`` that
        have a partner. ``match1.sum() == match2.sum()``.

    Examples:
        >>> import numpy as np
        >>> a = np.zeros((300, 400), bool); a[10, 5:45] = True  # tolerance 0.0075 · 500 = 3.75 px
        >>> b = np.zeros((300, 400), bool); b[12, 5:40] = True
        >>> m1, m2 = correspond_pixels(a, b)
        >>> int(m1.sum()), int(m2.sum())
        (35, 35)
    """
    bmap1 = np.asarray(bmap1) != 0
    bmap2 = np.asarray(bmap2) != 0
    if bmap1.ndim != 2 or bmap1.shape != bmap2.shape:
        raise ValueError(f"bmap1 and bmap2 must be 2-D maps of one shape, got {bmap1.shape} and {bmap2.shape}")
    matcher = PixelMatcher(bmap2, max_dist, outlier_cost, solver)
    pred_yx = np.argwhere(bmap1)
    pred_partner, ref_partner = matcher.match(pred_yx)
    match1 = np.zeros(bmap1.shape, dtype=bool)
    match2 = np.zeros(bmap2.shape, dtype=bool)
    hit = pred_partner >= 0
    match1[pred_yx[hit, 0], pred_yx[hit, 1]] = True
    hit = ref_partner >= 0
    match2[matcher.ref_yx[hit, 0], matcher.ref_yx[hit, 1]] = True
    return match1, match2
