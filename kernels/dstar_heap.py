"""The priority queue U of the compiled D* Lite planners (taiphero.kernels.dstar): an
indexed binary heap per planner row, two keys per heap place (k1 at 2 i, k2 at 2 i + 1),
`node` the vertex at each place and `pos` each vertex's place (-1 when not in U); ties
break on the vertex index, as the Python planner's (k1, k2, s) tuples do."""

import taichi as ti

SIZE = 3  # the heap size's column of a planner's `meta` row (taiphero.kernels.dstar)
T = ti.template()  # a ti.func's array argument (a kernel's ndarray)


@ti.func
def less(g: T, rhs: T, key: T, node: T, p: ti.i32, i: ti.i32, j: ti.i32) -> ti.i32:
    """Heap entry i before entry j: by (k1, k2, vertex)."""
    ka, kb = key[p, 2 * i], key[p, 2 * j]
    out = ka < kb
    if ka == kb:
        a2, b2 = key[p, 2 * i + 1], key[p, 2 * j + 1]
        out = a2 < b2 or (a2 == b2 and node[p, i] < node[p, j])
    return out


@ti.func
def swap(key: T, node: T, pos: T, p: ti.i32, i: ti.i32, j: ti.i32):
    a, b = node[p, i], node[p, j]
    node[p, i], node[p, j] = b, a
    key[p, 2 * i], key[p, 2 * j] = key[p, 2 * j], key[p, 2 * i]
    key[p, 2 * i + 1], key[p, 2 * j + 1] = key[p, 2 * j + 1], key[p, 2 * i + 1]
    pos[p, a], pos[p, b] = j, i


@ti.func
def sift(g: T, rhs: T, key: T, node: T, pos: T, meta: T, p: ti.i32, i: ti.i32):
    """Restore the heap order around entry i (up, then down)."""
    k = i
    while k > 0:
        parent = (k - 1) // 2
        if less(g, rhs, key, node, p, k, parent):
            swap(key, node, pos, p, k, parent)
            k = parent
        else:
            break
    size = meta[p, SIZE]
    while True:
        left = 2 * k + 1
        if left >= size:
            break
        m = left
        if left + 1 < size and less(g, rhs, key, node, p, left + 1, left):
            m = left + 1
        if less(g, rhs, key, node, p, m, k):
            swap(key, node, pos, p, m, k)
            k = m
        else:
            break


@ti.func
def upsert(g: T, rhs: T, key: T, node: T, pos: T, meta: T, p: ti.i32, s: ti.i32, k1: ti.f64):
    """U.Insert or U.Update of vertex s with first key k1 (and k2 = min(g, rhs) now)."""
    i = pos[p, s]
    if i < 0:
        i = meta[p, SIZE]
        meta[p, SIZE] = i + 1
        node[p, i] = s
        pos[p, s] = i
    key[p, 2 * i] = k1
    key[p, 2 * i + 1] = ti.min(g[p, s], rhs[p, s])
    sift(g, rhs, key, node, pos, meta, p, i)


@ti.func
def remove(g: T, rhs: T, key: T, node: T, pos: T, meta: T, p: ti.i32, s: ti.i32):
    """U.Remove of vertex s (nothing if it is not in U)."""
    i = pos[p, s]
    if i >= 0:
        pos[p, s] = -1
        last = meta[p, SIZE] - 1
        meta[p, SIZE] = last
        if i != last:
            moved = node[p, last]
            node[p, i] = moved
            key[p, 2 * i] = key[p, 2 * last]
            key[p, 2 * i + 1] = key[p, 2 * last + 1]
            pos[p, moved] = i
            sift(g, rhs, key, node, pos, meta, p, i)
