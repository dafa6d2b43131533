#include "neighbors.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <stdexcept>

#include "neighbor_search.hpp"
#include "pair_kernel.hpp"  // grain_pass_width

#ifdef _OPENMP
#include <omp.h>
#endif

namespace saltation {

namespace {
// v resized to size, its capacity grown by 1/32 over it when it must grow:
// std::vector would double it, and update_around's arrays and their spares
// would then take up to twice the list's memory.
template <class V>
void resize_with_little_room(V& v, size_t size) {
    if (v.capacity() < size) v.reserve(size + size / 32);
    v.resize(size);
}

// The neighbour rows c - k .. c + k of row c among count (periodic), each
// once: all of them when 2k + 1 >= count.
void rows_around(int c, int k, int count, std::vector<int>& out) {
    out.clear();
    if (2 * k + 1 >= count) {
        for (int q = 0; q < count; ++q) out.push_back(q);
    } else {
        for (int q = c - k; q <= c + k; ++q) out.push_back((q % count + count) % count);
    }
}
}  // namespace

template <class Visit>
void NeighborList::Grid::for_cells_around(int64_t id, int k, Visit&& visit) const {
    int ix, iy;
    int64_t iz;
    coords(id, ix, iy, iz);
    std::vector<int> jxs, jys;
    rows_around(ix, k, nx, jxs);
    rows_around(iy, k, ny, jys);
    for (int64_t jz = std::max<int64_t>(-1, iz - k); jz <= iz + k; ++jz)
        for (const int jy : jys)
            for (const int jx : jxs) visit(cell_id(jx, jy, jz));
}

void NeighborList::bring_references_to_grains(int n, const double* pos, double lx, double ly) {
    for (int axis = 0; axis < 2; ++axis) {
        const double length = axis == 0 ? lx : ly;
        const double* p = pos + axis * (size_t)n;
        double* ref = ref_pos.data() + axis * (size_t)n;
        for (int i = 0; i < n; ++i) {
            if (p[i] - ref[i] > 0.5 * length) ref[i] += length;
            else if (p[i] - ref[i] < -0.5 * length) ref[i] -= length;
        }
    }
}

NeighborList::Grid NeighborList::grid_for(int n, const double* radius, const Box& box, double& h_wide,
                                          double& cut) const {
    // Cells fit the pairs of grains with h <= kWideHalfSkin d_max: each such
    // pair is found in the 27 cells around its owner. The few wider grains
    // (fast ones) search more cells and find all their own pairs, so that
    // they do not widen every grain's search.
    double dmax = 0.0;
    for (int i = 0; i < n; ++i) dmax = std::max(dmax, 2.0 * radius[i]);
    h_wide = kWideHalfSkin * dmax;
    cut = 0.0;
    for (int i = 0; i < n; ++i)
        cut = std::max(cut, 2.0 * (radius[i] + std::min(half_skin[i], h_wide)));
    Grid g;
    g.nx = std::max(1, (int)std::floor(box.lx / cut));
    g.ny = std::max(1, (int)std::floor(box.ly / cut));
    if (g.nx < 3 || g.ny < 3)
        throw std::invalid_argument(kNarrowBoxMessage);
    g.lx = box.lx;
    g.ly = box.ly;
    g.cx = box.lx / g.nx;
    g.cy = box.ly / g.ny;
    g.cz = cut;
    uint64_t buckets = 1;
    while (buckets < 2 * (uint64_t)std::max(n, 1)) buckets <<= 1;
    g.mask = buckets - 1;
    return g;
}

void NeighborList::link_all(int n, const double* radius, const Grid& g, double cut) {
    grid_ = g;
    cell_reach_ = 0.5 * cut;
    bucket_head_.assign(g.mask + 1, -1);
    next_in_bucket_.assign(n, -1);
    cell_of_.resize(n);
    wide_.clear();
    for (int i = 0; i < n; ++i) link(i, radius);
    grid_valid_ = true;
}

void NeighborList::set_half_skin(int n, const double* h, const uint8_t* frozen) {
    grid_valid_ = false;  // until build() links the grains anew
    half_skin.resize(n);
    skin_room = INFINITY;
    for (int i = 0; i < n; ++i) {
        half_skin[i] = frozen[i] ? 0.0 : h[i];
        if (!frozen[i]) skin_room = std::min(skin_room, h[i]);
    }
}

void NeighborList::build(int n, const double* pos, const double* radius, const uint8_t* frozen,
                         const Box& box, const double* h) {
    const double* x = pos;
    const double* y = pos + n;
    const double* z = pos + 2 * n;
    set_half_skin(n, h, frozen);

    double h_wide, cut;
    const Grid g = grid_for(n, radius, box, h_wide, cut);
    auto is_wide = [&](int i) { return half_skin[i] > h_wide; };
    const uint64_t buckets = g.mask + 1;

    // Hash every grain into its cell (counting sort by bucket; stable in i).
    cell_of_.resize(n);
    bucket_of_.resize(n);
    bucket_start_.assign(buckets + 1, 0);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
        cell_of_[i] = g.cell_at(x[i], y[i], z[i]);
        bucket_of_[i] = g.bucket(cell_of_[i]);
    }
    for (int i = 0; i < n; ++i) bucket_start_[bucket_of_[i] + 1]++;
    for (uint64_t b = 0; b < buckets; ++b) bucket_start_[b + 1] += bucket_start_[b];
    // Grains in bucket order (stable in i), with packed copies of what the
    // search reads (the reach r + h in place of the radius), so that a cell's
    // grains are contiguous in memory. kSlotPadding zeroed slots follow
    // each array, so that a vector test may read whole groups past a range's
    // end (neighbor_search.hpp).
    bucket_items_.resize(n + kSlotPadding);
    sorted_pos_.resize(4 * (size_t)n + kSlotPadding);
    sorted_cell_.resize(n + kSlotPadding);
    sorted_kind_.resize(n + kSlotPadding);
    std::fill_n(bucket_items_.begin() + n, kSlotPadding, 0);
    std::fill_n(sorted_pos_.begin() + 4 * (size_t)n, kSlotPadding, 0.0);
    std::fill_n(sorted_cell_.begin() + n, kSlotPadding, 0);
    std::fill_n(sorted_kind_.begin() + n, kSlotPadding, 0);
    double* px = sorted_pos_.data();
    double* py = px + n;
    double* pz = py + n;
    double* pr = pz + n;
    {
        std::vector<int32_t> fill(bucket_start_.begin(), bucket_start_.end() - 1);
        for (int i = 0; i < n; ++i) {
            const int32_t s = fill[bucket_of_[i]]++;
            bucket_items_[s] = i;
            sorted_cell_[s] = cell_of_[i];
            sorted_kind_[s] = (frozen[i] ? kSlotFrozen : 0) | (is_wide(i) ? kSlotWide : 0);
            px[s] = x[i];
            py[s] = y[i];
            pz[s] = z[i];
            pr[s] = radius[i] + half_skin[i];
        }
    }

    // The up to 27 cells around a cell as runs of consecutive cells along x
    // (a row splits where it wraps around the periodic x, or the bucket
    // table wraps) with their bucket ranges; grains are visited in bucket
    // order, so this is recomputed only when the cell changes.
    struct Stencil {
        int64_t cell = INT64_MIN;
        int count = 0;
        int64_t first[27], last[27];  // cell ids first..last
        int32_t begin[27], end[27];
    };
    // The periodic neighbour rows c - 1, c, c + 1 of row c of count.
    auto around = [](int c, int count, int (&out)[3]) {
        out[0] = c == 0 ? count - 1 : c - 1;
        out[1] = c;
        out[2] = c == count - 1 ? 0 : c + 1;
    };
    auto set_stencil = [&](int64_t id, Stencil& st) {
        st.cell = id;
        st.count = 0;
        int ix, iy;
        int64_t iz;
        g.coords(id, ix, iy, iz);
        auto add_run = [&](int64_t first, int64_t last) {
            const uint32_t b0 = g.bucket(first), b1 = g.bucket(last);
            if (b0 > b1) {  // the bucket table wraps inside the run: one cell at a time
                for (int64_t c = first; c <= last; ++c) {
                    const uint32_t b = g.bucket(c);
                    st.first[st.count] = st.last[st.count] = c;
                    st.begin[st.count] = bucket_start_[b];
                    st.end[st.count++] = bucket_start_[b + 1];
                }
                return;
            }
            st.first[st.count] = first;
            st.last[st.count] = last;
            st.begin[st.count] = bucket_start_[b0];
            st.end[st.count++] = bucket_start_[b1 + 1];
        };
        int jys[3];
        around(iy, g.ny, jys);
        for (int dz = -1; dz <= 1; ++dz) {
            const int64_t jz = iz + dz;
            if (jz < -1) continue;
            for (const int jy : jys) {
                const int64_t row = g.cell_id(0, jy, jz);
                if (ix == 0) {
                    add_run(row, row + 1);
                    add_run(row + g.nx - 1, row + g.nx - 1);
                } else if (ix == g.nx - 1) {
                    add_run(row + g.nx - 2, row + g.nx - 1);
                    add_run(row, row);
                } else {
                    add_run(row + ix - 1, row + ix + 1);
                }
            }
        }
    };
    // Whether the grains in slots a and b are within reach of each other:
    // closer than reach_a + reach_b, periodic in x and y.
    auto within_reach = [&](int a, int b) {
        const double dx = min_image(px[a] - px[b], box.lx);
        const double dy = min_image(py[a] - py[b], box.ly);
        const double dz = pz[a] - pz[b];
        const double rc = pr[a] + pr[b];
        return dx * dx + dy * dy + dz * dz < rc * rc;
    };
    // Append to out every candidate j of grain i (slot si in bucket order;
    // not a wide grain): within reach_i + reach_j, in the cells around i, not
    // wide, and (half list) mobile j > i or any frozen j. Branch-free: which
    // candidates pass is close to a coin toss (j > i half the time), so each
    // slot's test is computed whole and the cursor advances by its outcome.
    const int width = grain_pass_width();  // 8, 4: the vector tests (neighbor_search.hpp)
    const CandidateArgs ca{px, py, pz, pr, sorted_cell_.data(), bucket_items_.data(),
                           sorted_kind_.data(), box.lx, box.ly};
    auto find_candidates = [&](int si, Stencil& st, std::vector<int32_t>& out) {
        const int i = bucket_items_[si];
        if (sorted_cell_[si] != st.cell) set_stencil(sorted_cell_[si], st);
        size_t slots = 0;
        for (int c = 0; c < st.count; ++c) slots += st.end[c] - st.begin[c];
        size_t kept = out.size();
        if (width > 1) {  // the same test 8 or 4 slots at a time
            out.resize(kept + slots + 8);
            const auto find = width == 8 ? find_candidates_avx512 : find_candidates_avx2;
            out.resize(kept + find(ca, si, st.first, st.last, st.begin, st.end, st.count, out.data() + kept));
            return;
        }
        out.resize(kept + slots);  // room for every slot; trimmed to the kept ones
        int32_t* dst = out.data();
        for (int c = 0; c < st.count; ++c) {
            const int64_t first = st.first[c], last = st.last[c];
            for (int32_t s = st.begin[c]; s < st.end[c]; ++s) {
                const int j = bucket_items_[s];
                const uint8_t kind = sorted_kind_[s];
                const bool keep = (sorted_cell_[s] >= first) & (sorted_cell_[s] <= last) & (j != i) &
                                  ((kind & kSlotWide) == 0) &
                                  (((kind & kSlotFrozen) != 0) | (j > i)) & within_reach(si, s);
                dst[kept] = j;
                kept += keep;
            }
        }
        out.resize(kept);
    };

    // The pairs of the wide grains, each found once, by the wider grain of
    // the pair (of two as wide, the lower index), in the cells within twice
    // its reach: as (owner, partner), the owner being the lower index, or the
    // mobile grain against a frozen one, as in the half list. Sorted, so
    // that the list does not depend on the thread count.
    std::vector<std::pair<int32_t, int32_t>> wide_pairs;
    for (int si = 0; si < n; ++si) {
        if (!(sorted_kind_[si] & kSlotWide)) continue;
        const int w = bucket_items_[si];
        const double rw = pr[si];
        const int k = (int)std::ceil(2.0 * rw / cut);
        g.for_cells_around(sorted_cell_[si], k, [&](int64_t target) {
            const uint32_t b = g.bucket(target);
            for (int32_t s = bucket_start_[b]; s < bucket_start_[b + 1]; ++s) {
                const int j = bucket_items_[s];
                if (sorted_cell_[s] != target || j == w) continue;
                if ((sorted_kind_[s] & kSlotWide) && !(pr[s] < rw || (pr[s] == rw && j > w)))
                    continue;  // the other grain finds this pair
                if (!within_reach(si, s)) continue;
                if ((sorted_kind_[s] & kSlotFrozen) || w < j) wide_pairs.emplace_back(w, j);
                else wide_pairs.emplace_back(j, w);
            }
        });
    }
    std::sort(wide_pairs.begin(), wide_pairs.end());
    std::vector<int32_t> wide_start(n + 1, 0);  // wide_pairs of owner i: [wide_start[i], wide_start[i + 1])
    for (const auto& pair : wide_pairs) wide_start[pair.first + 1]++;
    for (int i = 0; i < n; ++i) wide_start[i + 1] += wide_start[i];

    // Keep the previous list to carry the tangential history over.
    old_start_.swap(start);
    old_index_.swap(index);
    old_history_.swap(history);
    // Grains are only ever appended, so indices below old_n keep their identity.
    const int old_n = old_start_.empty() ? 0 : std::min<int>(n, (int)old_start_.size() - 1);
    const int64_t e_old = (int64_t)old_index_.size();
    int64_t e = 0;
    // Entry k of owner i lists j, with the history of the pair if it was listed.
    auto set_entry = [&](int i, int64_t k, int j) {
        index[k] = j;
        if (i >= old_n) return;
        for (int64_t o = old_start_[i]; o < old_start_[i + 1]; ++o) {
            if (old_index_[o] == j) {
                for (int c = 0; c < 3; ++c) history[c * e + k] = old_history_[c * e_old + o];
                return;
            }
        }
    };

    // One search: each thread takes a contiguous range of the bucket order
    // (neighbouring grains share cells), buffers its candidates and counts
    // them per grain; after the prefix sum each thread copies the candidates
    // of a contiguous range of grains (in index order: the list entries it
    // writes are its own, where in bucket order both threads would write
    // into the same cache lines all over the list) into the CSR list, each
    // grain's wide pairs after them, and carries the history of pairs that
    // were already listed.
    start.assign(n + 1, 0);
    std::vector<int32_t> found_at(n, 0);    // where grain i's candidates start in its searcher's buffer
    std::vector<uint8_t> found_by(n, 0);    // that thread
#ifdef _OPENMP
    const int max_threads = omp_get_max_threads();
#else
    const int max_threads = 1;
#endif
    if ((int)thread_buffer_.size() < max_threads) thread_buffer_.resize(max_threads);
    if (max_threads > 255) throw std::invalid_argument("the neighbour search runs on at most 255 threads");
    std::vector<const int32_t*> buffers(max_threads);
#pragma omp parallel
    {
#ifdef _OPENMP
        const int tid = omp_get_thread_num(), nth = omp_get_num_threads();
#else
        const int tid = 0, nth = 1;
#endif
        const int lo = (int)((int64_t)n * tid / nth), hi = (int)((int64_t)n * (tid + 1) / nth);
        // The thread's buffer, moved to its own stack: the headers of the
        // buffers in thread_buffer_ share cache lines, and appending to a
        // buffer writes its header for every grain.
        std::vector<int32_t> buf;
        buf.swap(thread_buffer_[tid]);
        buf.clear();
        Stencil stencil;
        for (int si = lo; si < hi; ++si) {
            const int i = bucket_items_[si];
            if (sorted_kind_[si]) continue;  // frozen: no list; wide: its pairs are in wide_pairs
            const size_t before = buf.size();
            find_candidates(si, stencil, buf);
            start[i + 1] = (int64_t)(buf.size() - before);
            found_at[i] = (int32_t)before;
            found_by[i] = (uint8_t)tid;
        }
        buffers[tid] = buf.data();
#pragma omp barrier
#pragma omp single
        {
            for (int i = 0; i < n; ++i) start[i + 1] += start[i] + (wide_start[i + 1] - wide_start[i]);
            e = start[n];
            index.resize(e);
            history.assign(3 * e, 0.0);
        }
        for (int i = lo; i < hi; ++i) {
            if (frozen[i]) continue;
            const int64_t wide_first = start[i + 1] - (wide_start[i + 1] - wide_start[i]);
            const int32_t* found = buffers[found_by[i]] + found_at[i];
            for (int64_t k = start[i]; k < wide_first; ++k) set_entry(i, k, *found++);
            for (int64_t k = wide_first; k < start[i + 1]; ++k)
                set_entry(i, k, wide_pairs[wide_start[i] + (k - wide_first)].second);
        }
        buf.swap(thread_buffer_[tid]);  // kept for the next build
    }

    ref_pos.assign(pos, pos + 3 * (size_t)n);
    moved_bound = 0.0;
    link_all(n, radius, g, cut);  // the grid, kept for update_around
    // The previous list and the sorted copies are only needed during a build.
    std::vector<double>().swap(sorted_pos_);
    std::vector<int64_t>().swap(sorted_cell_);
    std::vector<uint8_t>().swap(sorted_kind_);
    AlignedVector<int64_t>().swap(old_start_);
    AlignedVector<int32_t>().swap(old_index_);
    AlignedVector<double>().swap(old_history_);
    index_pairs(n, frozen);
    ++builds;
}

void NeighborList::link(int i, const double* radius) {
    const double* x = ref_pos.data();
    const size_t n = next_in_bucket_.size();
    if (radius[i] + half_skin[i] > cell_reach_) {
        cell_of_[i] = kWideCell;
        wide_.push_back(i);
        return;
    }
    cell_of_[i] = grid_.cell_of_reference(x[i], x[n + i], x[2 * n + i]);
    int32_t& head = bucket_head_[grid_.bucket(cell_of_[i])];
    next_in_bucket_[i] = head;
    head = i;
}

void NeighborList::unlink(int i) {
    if (cell_of_[i] == kWideCell) {
        wide_.erase(std::find(wide_.begin(), wide_.end(), i));
        return;
    }
    int32_t* at = &bucket_head_[grid_.bucket(cell_of_[i])];
    while (*at != i) at = &next_in_bucket_[*at];
    *at = next_in_bucket_[i];
}

void NeighborList::add_pairs_around(int g, const double* radius, const uint8_t* frozen, const Box& box,
                                    const std::vector<uint8_t>& moved,
                                    std::vector<std::pair<int32_t, int32_t>>& near) const {
    const size_t n = next_in_bucket_.size();
    const double* rx = ref_pos.data();
    const double* ry = rx + n;
    const double* rz = ry + n;
    const double reach_g = radius[g] + half_skin[g];
    // build()'s test (within_reach), on the references
    const auto consider = [&](int j) {
        if (j == g || (moved[j] && j < g)) return;
        const double dx = min_image(rx[g] - rx[j], box.lx);
        const double dy = min_image(ry[g] - ry[j], box.ly);
        const double dz = rz[g] - rz[j];
        const double rc = reach_g + (radius[j] + half_skin[j]);
        if (dx * dx + dy * dy + dz * dz < rc * rc) {
            if (frozen[j] || g < j) near.emplace_back(g, j);
            else near.emplace_back(j, g);
        }
    };
    // The grid's grains reach at most cell_reach_, and cells are at least
    // cz = 2 cell_reach_ wide: those within reach lie k cells around.
    const int k = (int)std::ceil((reach_g + cell_reach_) / grid_.cz);
    grid_.for_cells_around(grid_.cell_of_reference(rx[g], ry[g], rz[g]), k, [&](int64_t cell) {
        for (int j = bucket_head_[grid_.bucket(cell)]; j >= 0; j = next_in_bucket_[j])
            if (cell_of_[j] == cell) consider(j);
    });
    for (const int j : wide_) consider(j);
}

std::vector<int64_t> NeighborList::update_around(int n, const double* radius, const uint8_t* frozen,
                                                 const Box& box, const double* pos,
                                                 const std::vector<int32_t>& moved,
                                                 const std::vector<double>& h_moved) {
    if (!grid_valid_) {  // a list loaded or renumbered since the last build
        double h_wide, cut;
        link_all(n, radius, grid_for(n, radius, box, h_wide, cut), cut);
    }
    double* ref = ref_pos.data();
    std::vector<uint8_t> is_moved(n, 0);
    for (size_t q = 0; q < moved.size(); ++q) {
        const int g = moved[q];
        is_moved[g] = 1;
        unlink(g);
        for (int c = 0; c < 3; ++c) ref[c * (size_t)n + g] = pos[c * (size_t)n + g];
        half_skin[g] = h_moved[q];
        link(g, radius);
    }
    std::vector<std::pair<int32_t, int32_t>> near;  // the moved grains' pairs, by owner
#pragma omp parallel
    {
        std::vector<std::pair<int32_t, int32_t>> mine;
#pragma omp for schedule(dynamic, 4)
        for (size_t q = 0; q < moved.size(); ++q) add_pairs_around(moved[q], radius, frozen, box, is_moved, mine);
#pragma omp critical(near_pairs)
        near.insert(near.end(), mine.begin(), mine.end());
    }
    std::sort(near.begin(), near.end());  // whatever the threads' order

    // The owners whose entries change: those of a pair in `near`, and those
    // listing a moved grain. The others' entries are copied as they are.
    const int64_t e_old = entries();
    std::vector<uint8_t> affected(n, 0);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
        uint8_t any = is_moved[i];
        for (int64_t k = start[i]; k < start[i + 1]; ++k) any |= is_moved[index[k]];
        affected[i] = any;
    }
    for (const auto& pair : near) affected[pair.first] = 1;
    // An affected owner's entries: those of pairs without a moved grain,
    // and those of moved grains still within reach, kept in order; then its
    // pairs of `near` not listed before. A pair no longer within reach is
    // not in contact, so it has no history to keep.
    std::vector<uint8_t> listed(near.size(), 0);  // near[q] was in the list
    std::vector<uint8_t> keep(e_old, 1);
    AlignedVector<int64_t>& new_start = spare_start_;
    resize_with_little_room(new_start, n + 1);
    new_start[0] = 0;
    size_t next = 0;
    for (int i = 0; i < n; ++i) {
        int64_t count = start[i + 1] - start[i];
        if (affected[i]) {
            const size_t first = next;
            while (next < near.size() && near[next].first == i) ++next;
            count += (int64_t)(next - first);
            for (int64_t k = start[i]; k < start[i + 1]; ++k) {
                const int j = index[k];
                if (!is_moved[i] && !is_moved[j]) continue;
                size_t q = first;
                while (q < next && near[q].second != j) ++q;
                if (q < next) listed[q] = 1;  // counted in near
                else keep[k] = 0;
                --count;
            }
        }
        new_start[i + 1] = new_start[i] + count;
    }
    const int64_t e = new_start[n];
    AlignedVector<int32_t>& new_index = spare_index_;
    AlignedVector<int32_t>& new_owner = spare_owner_;
    AlignedVector<double>& new_history = spare_history_;
    AlignedVector<double>& new_coef = spare_coef_;
    AlignedVector<uint8_t>& new_to_frozen = spare_to_frozen_;
    resize_with_little_room(new_index, e);
    resize_with_little_room(new_owner, e);
    resize_with_little_room(new_history, 3 * (size_t)e);
    resize_with_little_room(new_coef, e);
    resize_with_little_room(new_to_frozen, e + 3);
    std::fill_n(new_to_frozen.begin() + e, 3, 0);  // padding, as index_pairs
    // Entry k (kept) to entry out; raw pointers, so that the loops over the
    // unaffected owners' entries run without reloading them.
    const int32_t* __restrict index_in = index.data();
    const int32_t* __restrict owner_in = owner.data();
    const uint8_t* __restrict to_frozen_in = to_frozen.data();
    const double* __restrict coef_in = pair_coef.data();
    const double* __restrict history_in = history.data();
    int32_t* __restrict index_out = new_index.data();
    int32_t* __restrict owner_out = new_owner.data();
    uint8_t* __restrict to_frozen_out = new_to_frozen.data();
    double* __restrict coef_out = new_coef.data();
    double* __restrict history_out = new_history.data();
    const auto copy = [&](int64_t k, int64_t out) {
        index_out[out] = index_in[k];
        owner_out[out] = owner_in[k];
        to_frozen_out[out] = to_frozen_in[k];
        coef_out[out] = coef_in[k];
        for (int c = 0; c < 3; ++c) history_out[c * e + out] = history_in[c * e_old + k];
    };
    // Each owner writes its own entries, so the threads share the owners.
    std::vector<int64_t> added;
#pragma omp parallel
    {
        std::vector<int64_t> mine;  // this thread's new entries
#pragma omp for schedule(static)
        for (int i = 0; i < n; ++i) {
            if (!affected[i]) {
                const int64_t shift = new_start[i] - start[i];
                for (int64_t k = start[i]; k < start[i + 1]; ++k) copy(k, k + shift);
                continue;
            }
            int64_t out = new_start[i];
            for (int64_t k = start[i]; k < start[i + 1]; ++k)
                if (keep[k]) copy(k, out++);
            size_t q = std::lower_bound(near.begin(), near.end(), std::make_pair(i, INT32_MIN)) - near.begin();
            for (; q < near.size() && near[q].first == i; ++q) {
                if (listed[q]) continue;
                const int j = near[q].second;
                index_out[out] = j;
                owner_out[out] = i;
                to_frozen_out[out] = frozen[j];
                for (int c = 0; c < 3; ++c) history_out[c * e + out] = 0.0;
                mine.push_back(out++);
            }
        }
#pragma omp critical(added_entries)
        added.insert(added.end(), mine.begin(), mine.end());
    }
    start.swap(new_start);
    index.swap(new_index);
    owner.swap(new_owner);
    history.swap(new_history);
    pair_coef.swap(new_coef);
    to_frozen.swap(new_to_frozen);
    slid.assign(e, 0);
    find_partitions(n);
    ++local_updates;
    return added;
}

void NeighborList::renumber(int n, const int32_t* slot, const uint8_t* frozen) {
    grid_valid_ = false;  // indexed by the old numbers
    const int64_t e = entries();
    struct Entry {
        int32_t owner, partner;
        int64_t from;  // the old entry
        bool flip;     // owner and partner swapped
    };
    std::vector<Entry> moved(e);
    for (int i = 0; i < n; ++i)
        for (int64_t k = start[i]; k < start[i + 1]; ++k) {
            int a = slot[i], b = slot[index[k]];
            const bool flip = !frozen[b] && b < a;  // a half list: mobile pairs owned by the lower index
            if (flip) std::swap(a, b);
            moved[k] = {a, b, k, flip};
        }
    std::sort(moved.begin(), moved.end(), [](const Entry& p, const Entry& q) {
        return p.owner != q.owner ? p.owner < q.owner : p.partner < q.partner;
    });
    AlignedVector<double> h(3 * (size_t)e);
    start.assign(n + 1, 0);
    for (int64_t k = 0; k < e; ++k) {
        const Entry& m = moved[k];
        ++start[m.owner + 1];
        index[k] = m.partner;
        const double sign = m.flip ? -1.0 : 1.0;
        for (int c = 0; c < 3; ++c) h[c * e + k] = sign * history[c * e + m.from];
    }
    for (int i = 0; i < n; ++i) start[i + 1] += start[i];
    history.swap(h);
    const auto follow = [&](AlignedVector<double>& a, int blocks) {  // blocks of n values
        if (a.size() != (size_t)blocks * n) return;
        AlignedVector<double> b(a.size());
        for (int c = 0; c < blocks; ++c)
            for (int i = 0; i < n; ++i) b[(size_t)c * n + slot[i]] = a[(size_t)c * n + i];
        a.swap(b);
    };
    follow(ref_pos, 3);
    follow(half_skin, 1);
}

void NeighborList::index_pairs(int n, const uint8_t* frozen) {
    const int64_t e = entries();
    owner.resize(e);
    to_frozen.assign(e + 3, 0);  // padding: the kernels read 4 bytes at an entry
    slid.assign(e, 0);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i)
        for (int64_t k = start[i]; k < start[i + 1]; ++k) {
            owner[k] = i;
            to_frozen[k] = frozen[index[k]];
        }
    find_partitions(n);
}

void NeighborList::find_partitions(int n) {
    // Equal shares of the entries, and the grains each share touches.
    const int64_t e = entries();
#pragma omp parallel for schedule(static)
    for (int p = 0; p < kPartitions; ++p) {
        Partition& part = partitions[p];
        part.k0 = e * p / kPartitions;
        part.k1 = e * (p + 1) / kPartitions;
        int lo = n, hi = 0;
        for (int64_t k = part.k0; k < part.k1; ++k) {
            lo = std::min({lo, owner[k], index[k]});
            hi = std::max({hi, owner[k] + 1, index[k] + 1});
        }
        part.lo = std::min(lo, hi);
        part.hi = hi;
    }
}

std::vector<double> NeighborList::history_rows() const {
    const int64_t e = entries();
    std::vector<double> rows(3 * e);
    for (int64_t k = 0; k < e; ++k)
        for (int c = 0; c < 3; ++c) rows[3 * k + c] = history[c * e + k];
    return rows;
}

void NeighborList::set_history_rows(const double* rows) {
    const int64_t e = entries();
    history.resize(3 * e);
    for (int64_t k = 0; k < e; ++k)
        for (int c = 0; c < 3; ++c) history[c * e + k] = rows[3 * k + c];
}

size_t NeighborList::memory_bytes() const {
    size_t buffers = 0;
    for (const auto& b : thread_buffer_) buffers += b.capacity() * sizeof(int32_t);
    return buffers + start.capacity() * sizeof(int64_t) + index.capacity() * sizeof(int32_t) +
           (history.capacity() + pair_coef.capacity() + ref_pos.capacity() + half_skin.capacity()) *
               sizeof(double) +
           owner.capacity() * sizeof(int32_t) + to_frozen.capacity() + slid.capacity() +
           cell_of_.capacity() * sizeof(int64_t) + bucket_of_.capacity() * sizeof(uint32_t) +
           (bucket_start_.capacity() + bucket_items_.capacity()) * sizeof(int32_t) +
           sorted_pos_.capacity() * sizeof(double) + sorted_cell_.capacity() * sizeof(int64_t) +
           sorted_kind_.capacity() +
           old_start_.capacity() * sizeof(int64_t) + old_index_.capacity() * sizeof(int32_t) +
           old_history_.capacity() * sizeof(double) +
           (bucket_head_.capacity() + next_in_bucket_.capacity() + wide_.capacity()) * sizeof(int32_t) +
           spare_start_.capacity() * sizeof(int64_t) +
           (spare_index_.capacity() + spare_owner_.capacity()) * sizeof(int32_t) +
           (spare_history_.capacity() + spare_coef_.capacity()) * sizeof(double) + spare_to_frozen_.capacity();
}

}  // namespace saltation
