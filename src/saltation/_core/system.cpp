#include "system.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "drag_kernel.hpp"
#include "grain_pass.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace saltation {

namespace {
inline int thread_id() {
#ifdef _OPENMP
    return omp_get_thread_num();
#else
    return 0;
#endif
}
inline int max_threads() {  // of the next parallel region
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}
inline int num_threads() {
#ifdef _OPENMP
    return omp_get_num_threads();
#else
    return 1;
#endif
}
void require(bool ok, const std::string& msg) {
    if (!ok) throw std::invalid_argument(msg);
}
}  // namespace

System::System(const SystemParams& p, const std::vector<double>& pos_rows,
               const std::vector<double>& rad, const std::vector<double>& density,
               const std::vector<uint8_t>& frz)
    : params(p) {
    n = (int)rad.size();
    require(pos_rows.size() == 3 * rad.size(), "positions must have shape (N, 3)");
    require(density.size() == rad.size(), "density must have one value per grain");
    require(frz.size() == rad.size(), "frozen must have one value per grain");
    pos.resize(3 * (size_t)n);
    for (int i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) pos[(size_t)a * n + i] = pos_rows[3 * (size_t)i + a];
    radius.assign(rad.begin(), rad.end());
    frozen.assign(frz.begin(), frz.end());
    mass.resize(n);
    for (int i = 0; i < n; ++i) {
        require(radius[i] > 0.0 && std::isfinite(radius[i]), "radius must be > 0 and finite");
        require(density[i] > 0.0 && std::isfinite(density[i]), "density must be > 0 and finite");
        mass[i] = density[i] * 4.0 / 3.0 * M_PI * radius[i] * radius[i] * radius[i];
    }
    validate();
    vel.assign(3 * (size_t)n, 0.0);
    omega.assign(3 * (size_t)n, 0.0);
    force.assign(3 * (size_t)n, 0.0);
    torque.assign(3 * (size_t)n, 0.0);
    resize_per_grain();
    wind.configure(params.wind, params.lx, params.ly, params.lz);
    acc.resize(std::max(1, (int)std::ceil(params.lz / params.measure.profile_dz)));
    ensure_neighbors();
    compute_forces(false, false, false);  // set-up forces; the history only advances with time steps
}

void System::validate() const {
    const auto& c = params.contact;
    require(params.lx > 0 && params.ly > 0 && params.lz > 0, "box lengths must be > 0");
    require(c.kn > 0, "contact.kn must be > 0");
    require(c.kt >= 0, "contact.kt must be >= 0");
    require(c.mu >= 0, "contact.mu must be >= 0");
    if (c.use_restitution)
        require(c.restitution > 0 && c.restitution <= 1, "contact.restitution must be in (0, 1]");
    else
        require(c.gamma_n >= 0 && c.gamma_t >= 0, "contact.gamma_n and gamma_t must be >= 0");
    require(params.dt > 0, "dt must be > 0");
    require(params.skin_min > 0 && params.skin_min <= params.skin,
            "skin_min must be > 0 and <= skin");
    // The cell grid needs 3 cells across x and y at the largest skin a list
    // build may choose (NeighborList::build checks the same at each build).
    double dmax = 0.0;
    for (double r : radius) dmax = std::max(dmax, 2.0 * r);
    const double cut = dmax + std::min(params.skin, 2.0 * NeighborList::kWideHalfSkin * dmax);
    require(params.lx >= 3.0 * cut && params.ly >= 3.0 * cut, kNarrowBoxMessage);
    require(params.measure.sample_period >= 1 && params.measure.profile_period >= 1,
            "measure periods must be >= 1");
    require(params.measure.profile_dz > 0, "measure.profile_dz must be > 0");
    require(params.grains_per_thread >= 0, "grains_per_thread must be >= 0 (0: no limit)");
}

void System::resize_per_grain() {
    inv_mass.resize(n);
    inv_inertia.resize(n);
    drag_a_.resize(n);
    drag_k_.resize(n);
    for (auto* v : {&drag_rx_, &drag_fac_}) AlignedVector<double>().swap(*v);  // made when needed
    AlignedVector<int32_t>().swap(drag_cell_);
    for (int i = 0; i < n; ++i) {
        // I = m d^2 / 10 (solid sphere, DESIGN §2.1)
        const double d = 2.0 * radius[i];
        inv_mass[i] = frozen[i] ? 0.0 : 1.0 / mass[i];
        inv_inertia[i] = frozen[i] ? 0.0 : 10.0 / (mass[i] * d * d);
        const DragCoefficients dc = drag_coefficients(d, params.wind.rho_f, params.wind.mu_f);
        drag_a_[i] = dc.a;
        drag_k_[i] = dc.k;
    }
    contacts.resize(n, 0);
    floor_history.resize(3 * (size_t)n, 0.0);
    airborne.resize(n, 0);
    liftoff.resize(6 * (size_t)n, 0.0);
    image_x.resize(n, 0);
    const auto& cp = params.contact;
    const double lnz = std::log(cp.restitution);
    // 2 zeta sqrt(kn), zeta = -ln e / sqrt(pi^2 + ln^2 e) (DESIGN §2.2)
    const double factor =
        cp.use_restitution ? 2.0 * (-lnz / std::sqrt(M_PI * M_PI + lnz * lnz)) * std::sqrt(cp.kn) : 0.0;
    damping_law_ = {cp.use_restitution, factor, cp.gamma_n, cp.gamma_t};
}

Damping System::damping_for(double meff) const { return damping_law_.of<ScalarLanes>(meff); }

double System::contact_time_lightest_pair() const {
    double mmin = INFINITY;
    for (int i = 0; i < n; ++i)
        if (!frozen[i]) mmin = std::min(mmin, mass[i]);
    if (!std::isfinite(mmin)) return INFINITY;
    const double meff = 0.5 * mmin;
    const double gn = damping_for(meff).cn / meff;  // gamma_n (1/s)
    const double w2 = params.contact.kn / meff - 0.25 * gn * gn;
    return w2 > 0 ? M_PI / std::sqrt(w2) : INFINITY;
}

void System::ensure_neighbors() {
    // Lists are only invalidated wholesale (construction, new grains, new
    // positions: ref_pos cleared); during steps drift() measures the motion.
    rebuild_if_moved(neighbors.ref_pos.size() == 3 * (size_t)n ? 0.0 : INFINITY);
}

void System::rebuild_if_moved(double excess) {
    if (!(excess > 0.0)) return;
    // Infinite: no list, or positions set from outside.
    if (std::isfinite(excess) && neighbors.can_update_locally(n) && update_list_locally()) return;
    const Box box{params.lx, params.ly, params.lz};
    std::vector<double> h(n);
    for (int i = 0; i < n; ++i) h[i] = half_skin_of(i);
    neighbors.build(n, pos.data(), radius.data(), frozen.data(), box, h.data());
    fill_pair_coefficients();
}

bool System::update_list_locally() {
    // The grains past kLocalUpdateReach of their half skin. In saltation one
    // grain at a time leaves its skin; a build gives every grain room anew,
    // an update only those it takes, so the others leave theirs one by one
    // soon after unless those close to it go with it (docs/benchmarks/README.md,
    // item 33: in 6 000 steps of a saltating state, 1 721 updates of 1 to 5
    // grains taking only those that left, 94 of 24 grains on average taking
    // those past 0.8).
    std::vector<int32_t> moved;
    std::vector<double> h;
    double room = INFINITY;  // NeighborList::skin_room after the update
    const size_t n2 = 2 * (size_t)n;
    const double* ref = neighbors.ref_pos.data();
    for (int i = 0; i < n; ++i) {
        if (frozen[i]) continue;
        const double dx = pos[i] - ref[i], dy = pos[n + i] - ref[n + i], dz = pos[n2 + i] - ref[n2 + i];
        const double hi = neighbors.half_skin[i];
        if (!(excess_of(dx, dy, dz, kLocalUpdateReach * hi) > 0.0)) {
            room = std::min(room, hi - std::sqrt(dx * dx + dy * dy + dz * dz));
            continue;
        }
        if ((int)moved.size() == kLocalUpdateGrains) return false;
        moved.push_back(i);
        h.push_back(half_skin_of(i));
        room = std::min(room, h.back());
    }
    if (moved.empty()) return false;
    const Box box{params.lx, params.ly, params.lz};
    for (const int64_t k : neighbors.update_around(n, radius.data(), frozen.data(), box, pos.data(), moved, h))
        neighbors.pair_coef[k] = pair_coefficient(neighbors.owner[k], neighbors.index[k]);
    neighbors.skin_room = room;
    neighbors.moved_bound = 0.0;
    return true;
}

double System::half_skin_of(int i) const {
    // A grain at speed v crosses its half skin in about kStepsPerBuild steps;
    // slower grains get a shorter reach, so a bed at rest keeps short lists
    // beside the fast grains of saltation. The renewal criterion stays exact.
    // 400 was the fastest of 50-800 on a saltating bed with full builds only
    // (docs/benchmarks/README.md), which came about every 180 steps as
    // accelerating grains left their skins. With local updates (item 33),
    // 1 600 lengthened that state's lists by 2.5 %.
    constexpr double kStepsPerBuild = 400.0;
    const double lo = 0.5 * params.skin_min, hi = 0.5 * params.skin;
    const double v2 = vel[i] * vel[i] + vel[n + i] * vel[n + i] + vel[2 * (size_t)n + i] * vel[2 * (size_t)n + i];
    return std::min(hi, std::max(lo, kStepsPerBuild * std::sqrt(v2) * params.dt));
}

void System::fill_pair_coefficients() {
    // m_eff = m_i m_j / (m_i + m_j), m_i against frozen grains (SI §S1.2); in
    // restitution mode store c_n = 2 zeta sqrt(kn m_eff), else m_eff itself.
    neighbors.pair_coef.resize(neighbors.index.size());
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i)
        for (int64_t k = neighbors.start[i]; k < neighbors.start[i + 1]; ++k)
            neighbors.pair_coef[k] = pair_coefficient(i, neighbors.index[k]);
}

double System::pair_coefficient(int i, int j) const {
    const double meff = frozen[j] ? mass[i] : mass[i] * mass[j] / (mass[i] + mass[j]);
    return params.contact.use_restitution ? damping_for(meff).cn : meff;
}

namespace {
// Wait until *flag == value (acquire): spin briefly, as the waits inside a
// force pass are short, then yield, so that a thread waiting for one that is
// not running (more threads than cores) gives it the core.
inline void wait_until_equal(const int64_t* flag, int64_t value) {
    for (int spins = 0; __atomic_load_n(flag, __ATOMIC_ACQUIRE) != value; ++spins) {
        if (spins < 4096) {
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#endif
        } else {
            std::this_thread::yield();
        }
    }
}

// The pair kernel prefetches kPrefetchAhead grains ahead of its owners
// (PairKernelArgs) when each thread has at least kPrefetchFromGrains grains,
// whose state (~550 B a grain) then no longer stays in a 2 MiB L2 from one
// step to the next. Measured on 1 thread (docs/benchmarks/README.md, item
// 19): 3 000 grains 2-3 % slower with it, 6 000 grains about 1 % slower,
// 12 000 grains 7-13 % faster, 30 000 grains 8-13 % faster.
constexpr int kPrefetchFromGrains = 8192, kPrefetchAhead = 1024;

// The grains [lo, hi) of thread tid of nth: the same split in every pass of a
// step, so that each thread updates the grains whose forces it summed. Each
// share starts at a multiple of kSumBlock (64) grains: its blocks' sums are
// its own (grain_pass.hpp), and its 8-wide loads and stores stay within
// cache lines (aligned.hpp), none shared with the next thread.
inline void grain_range(int n, int tid, int nth, int& lo, int& hi) {
    const auto start = [&](int t) {
        return t >= nth ? n : (int)((int64_t)n * t / nth / kSumBlock * kSumBlock);
    };
    lo = start(tid);
    hi = start(tid + 1);
}
}  // namespace

double* System::partition_rows(int p) {
    // From the first 64-byte boundary in the storage (which has one row to spare).
    const uintptr_t base = ((uintptr_t)row_storage_.data() + 63) & ~(uintptr_t)63;
    return (double*)base + (size_t)kRowWidth * row_offset_[p];
}

void System::kick_range(double h, int lo, int hi) {
    double* __restrict v = vel.data();
    double* __restrict w = omega.data();
    const double* __restrict f = force.data();
    const double* __restrict t = torque.data();
    const double* __restrict im = inv_mass.data();
    const double* __restrict ii = inv_inertia.data();
    // Frozen grains have 1/m = 1/I = 0 here, so the kick leaves them at rest.
    for (int c = 0; c < 3; ++c) {
        const size_t o = (size_t)c * n;
#pragma omp simd
        for (int i = lo; i < hi; ++i) {
            v[o + i] += h * im[i] * f[o + i];
            w[o + i] += h * ii[i] * t[o + i];
        }
    }
}

double System::drift_range(int lo, int hi, bool exact) {
    return exact ? drift_range_of<true>(lo, hi) : drift_range_of<false>(lo, hi);
}

// kExact: returns the largest excess d^2 - h^2 of a grain's squared
// displacement since the last list build over its squared half skin (the
// list is rebuilt if > 0); otherwise the largest squared speed, or infinity
// if the top wall reflected a grain. Every field the loop reads is a local
// (__restrict): the position stores could otherwise alias n, the box and
// the array pointers, which it would reload for every grain (item 25).
template <bool kExact>
double System::drift_range_of(int lo, int hi) {
    const size_t nn = (size_t)n;
    const double dt = params.dt, lx = params.lx, ly = params.ly, lz = params.lz;
    const bool top_wall = params.top_wall;
    double* __restrict x = pos.data();
    double* __restrict y = x + nn;
    double* __restrict z = y + nn;
    const double* __restrict vx = vel.data();
    const double* __restrict vy = vx + nn;
    double* __restrict vz = vel.data() + 2 * nn;
    const uint8_t* __restrict still = frozen.data();
    int32_t* __restrict image = image_x.data();
    const double* __restrict rad = radius.data();
    const bool have_ref = neighbors.ref_pos.size() == 3 * nn;
    double* __restrict ref_x = neighbors.ref_pos.data();
    double* __restrict ref_y = ref_x + nn;
    const double* __restrict ref_z = ref_x + 2 * nn;
    const double* __restrict half_skin = neighbors.half_skin.data();
    double m = have_ref || !kExact ? 0.0 : INFINITY;
    // The new position in locals, stored once: the stores through x, y, z
    // would otherwise be read back for each test (item 21).
    for (int i = lo; i < hi; ++i) {
        if (still[i]) continue;
        double xi = x[i] + dt * vx[i], yi = y[i] + dt * vy[i], zi = z[i] + dt * vz[i];
        // periodic x and y; the image count and the reference position
        // follow a wrap (KickDriftArgs)
        if (xi >= lx) {
            xi -= lx;
            ++image[i];
            if (have_ref) ref_x[i] -= lx;
        } else if (xi < 0.0) {
            xi += lx;
            --image[i];
            if (have_ref) ref_x[i] += lx;
        }
        if (yi >= ly) {
            yi -= ly;
            if (have_ref) ref_y[i] -= ly;
        } else if (yi < 0.0) {
            yi += ly;
            if (have_ref) ref_y[i] += ly;
        }
        // specular top wall (DESIGN §2.3)
        if (top_wall && zi + rad[i] > lz && vz[i] > 0.0) {
            zi = 2.0 * (lz - rad[i]) - zi;
            vz[i] = -vz[i];
            if (!kExact) m = INFINITY;
        }
        x[i] = xi;
        y[i] = yi;
        z[i] = zi;
        if constexpr (!kExact) {
            m = std::max(m, vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
        } else if (have_ref) {
            m = std::max(m, excess_of(xi - ref_x[i], yi - ref_y[i], zi - ref_z[i], half_skin[i]));
        }
    }
    return m;
}

double System::unmeasured_motion_limit() const {
    // While the bound on the motion since the list was renewed is well below
    // the least room a grain then had in its skin, the drift only tracks the
    // largest speed: no grain can have moved far enough to need a new list,
    // and the displacements need not be measured. Past 0.9 of it (room for
    // rounding) they are, every step, until the next renewal; the list is
    // renewed on exactly the same steps.
    return 0.9 * neighbors.skin_room;
}

bool System::drift_is_exact() const {
    const bool have_ref = neighbors.ref_pos.size() == 3 * (size_t)n;
    return !(neighbors.moved_bound < unmeasured_motion_limit()) || !have_ref;
}

KickDriftArgs System::drift_args(bool exact) {
    const bool have_ref = neighbors.ref_pos.size() == 3 * (size_t)n;
    double* ref = neighbors.ref_pos.data();
    return {pos.data(), pos.data() + n, pos.data() + 2 * (size_t)n,
            vel.data(), vel.data() + n, vel.data() + 2 * (size_t)n,
            omega.data(), omega.data() + n, omega.data() + 2 * (size_t)n,
            force.data(), force.data() + n, force.data() + 2 * (size_t)n,
            torque.data(), torque.data() + n, torque.data() + 2 * (size_t)n,
            inv_mass.data(), inv_inertia.data(), radius.data(), frozen.data(),
            image_x.data(), have_ref ? ref : nullptr, have_ref ? ref + n : nullptr,
            have_ref ? ref + 2 * (size_t)n : nullptr, neighbors.half_skin.data(),
            0.5 * params.dt, params.dt, params.lx, params.ly, params.lz, params.top_wall, exact};
}

double System::excess_after_drift(bool exact, double m) {
    if (exact) return m;
    neighbors.moved_bound += params.dt * std::sqrt(m);
    return neighbors.moved_bound < unmeasured_motion_limit() ? 0.0 : largest_excess();
}

double System::kick_and_drift() {
    const bool exact = drift_is_exact();
    const KickDriftArgs kd = drift_args(exact);
    const int width = grain_pass_width();
    double m = 0.0;
#pragma omp parallel reduction(max : m)
    {
        int lo, hi;
        grain_range(n, thread_id(), num_threads(), lo, hi);
        if (width == 8) {
            m = kick_drift_avx512(kd, lo, hi);
        } else if (width == 4) {
            m = kick_drift_avx2(kd, lo, hi);
        } else {
            kick_range(0.5 * params.dt, lo, hi);
            m = drift_range(lo, hi, exact);
        }
    }
    return excess_after_drift(exact, m);
}

double System::excess(int i) const {
    const double* x = pos.data();
    const double* ref = neighbors.ref_pos.data();
    const size_t n2 = 2 * (size_t)n;
    return excess_of(x[i] - ref[i], x[n + i] - ref[n + i], x[n2 + i] - ref[n2 + i], neighbors.half_skin[i]);
}

double System::largest_excess() const {
    if (neighbors.ref_pos.size() != 3 * (size_t)n) return INFINITY;
    double m = 0.0;
#pragma omp parallel for schedule(static) reduction(max : m)
    for (int i = 0; i < n; ++i)
        if (!frozen[i]) m = std::max(m, excess(i));
    return m;
}

// The floor contact of grain i, overlap > 0 (m), with m_eff = m_i (SI §S1.2);
// update_history stores its new tangential history. Kept out of line: few
// grains touch the floor, and the per-grain loop stays small without it.
// The 8-wide pass has its own copy, bit for bit this one (floor_contacts in
// grain_pass_avx512.cpp).
__attribute__((noinline)) ContactForce System::floor_contact(int i, double overlap, bool update_history) {
    const size_t n3 = (size_t)n;
    const double ri = radius[i];
    double* xs = &floor_history[3 * (size_t)i];
    const auto& cp = params.contact;
    const ContactForce cf = contact_force(
        {0.0, 0.0, 1.0}, overlap, {vel[i], vel[n3 + i], vel[2 * n3 + i]},
        {ri * omega[i], ri * omega[n3 + i], ri * omega[2 * n3 + i]}, cp.kn, cp.kt, cp.mu,
        damping_for(mass[i]), update_history ? params.dt : 0.0, {xs[0], xs[1], xs[2]});
    if (update_history) xs[0] = cf.xi.x, xs[1] = cf.xi.y, xs[2] = cf.xi.z;
    return cf;
}

int System::prepare_drag(int lo, int hi, bool cells) {
    // Eq. 1 for grains [lo, hi): v_x - u(z), then the drag factors in one
    // vectorised loop; with cells, the wind cell of each grain (-1 below h0)
    // for the drag histogram of the feedback.
    const double* z = pos.data() + 2 * (size_t)n;
    const double* vx = vel.data();
    int top = -1;
    for (int i = lo; i < hi; ++i) {
        const int c = wind.cell_of(z[i]);
        drag_rx_[i] = vx[i] - wind.velocity_in(z[i], c);
        if (cells) drag_cell_[i] = c;
        top = std::max(top, c);
    }
    drag_factors({drag_a_.data(), drag_k_.data(), drag_rx_.data(), vx + n, vx + 2 * (size_t)n,
                  drag_fac_.data()},
                 lo, hi);
    return top;
}

// Phase 2 of a force pass for grains [lo, hi): each grain's own forces
// (gravity, damping, drag, floor) plus its pair sums (the rows of the pair
// kernel); with kick_h > 0 (s), then its second half kick and hop tracking.
// Compiled with and without the wind and the global damping, so that the bed
// at rest runs a loop with no drag code in it, and a run one with no damping
// terms (3 % of the bed's step on the Zen 1 host, docs/benchmarks/README.md,
// item 25).
template <bool kWind, bool kDamped>
void System::sum_forces(int lo, int hi, bool update_history, double kick_h, bool kick_next,
                        DragBins* bins, const BlockSums& sums) {
    const double* z = pos.data() + 2 * (size_t)n;
    double* vx = vel.data();
    double* vy = vx + n;
    double* vz = vy + n;
    double* wx = omega.data();
    double* wy = wx + n;
    double* wz = wy + n;
    double* fx = force.data();
    double* fy = fx + n;
    double* fz = fy + n;
    double* tx = torque.data();
    double* ty = tx + n;
    double* tz = ty + n;
    const double g = params.gravity, visc = params.viscous_damping;
    const bool floor = params.floor;
    // The partitions' rows and bounds in locals: the stores below could
    // otherwise alias the bounds, which the loop would reload for every grain.
    double* rows[NeighborList::kPartitions];
    int part_lo[NeighborList::kPartitions], part_hi[NeighborList::kPartitions];
    for (int p = 0; p < NeighborList::kPartitions; ++p) {
        rows[p] = partition_rows(p);
        part_lo[p] = neighbors.partitions[p].lo;
        part_hi[p] = neighbors.partitions[p].hi;
    }
    // The drag and the ground's x-force of each block in 8 partial sums
    // each, grain i in sum i % 8, added up in order at the block's end: the
    // order of the 8-wide pass (grain_pass.hpp), which gives the same totals
    // to the bit.
    double drag[8] = {}, ground[8] = {};
    const auto end_block = [&](int b) {
        double d = 0.0, g = 0.0;
        for (double& x : drag) d += std::exchange(x, 0.0);
        for (double& x : ground) g += std::exchange(x, 0.0);
        sums.drag[b] = d;
        sums.ground[b] = g;
    };
    DragBins bin = bins ? *bins : DragBins{};  // a local copy, as in sum_forces_avx512
    for (int i = lo; i < hi; ++i) {
        if (i > lo && i % kSumBlock == 0) end_block(i / kSumBlock - 1);
        // The pair sums: this grain's row in each partition that touches it,
        // zeroed once read for the next pass (a frozen grain's too: it may be
        // a partner).
        double row[kRowWidth] = {};
        for (int p = 0; p < NeighborList::kPartitions; ++p) {
            if (i < part_lo[p] || i >= part_hi[p]) continue;
            double* r = rows[p] + (size_t)kRowWidth * (i - part_lo[p]);
            for (int c = 0; c < kRowWidth; ++c) row[c] += r[c];
            std::fill_n(r, kRowWidth, 0.0);
        }
        if (frozen[i]) {
            fx[i] = fy[i] = fz[i] = 0.0;
            tx[i] = ty[i] = tz[i] = 0.0;
            contacts[i] = 0;
            continue;
        }
        const double mi = mass[i], ri = radius[i];
        double f0 = 0.0, f1 = 0.0, f2 = -mi * g, t0 = 0.0, t1 = 0.0, t2 = 0.0;
        if constexpr (kDamped) {
            // Global viscous damping (bed preparation only) on translation and rotation.
            f0 = -visc * mi * vx[i];
            f1 = -visc * mi * vy[i];
            f2 = -mi * g - visc * mi * vz[i];
            const double vi = visc / inv_inertia[i];
            t0 = -vi * wx[i];
            t1 = -vi * wy[i];
            t2 = -vi * wz[i];
        }
        int nc = 0;

        if constexpr (kWind) {
            // Eq. 1: F = -(pi d^2/8) rho_f C_d |v_r| v_r, v_r = v - u(z) x
            const double fac = drag_fac_[i];
            const double dx = -fac * drag_rx_[i];
            f0 += dx;
            f1 -= fac * vy[i];
            f2 -= fac * vz[i];
            drag[i & 7] += dx;
            if (bins && drag_cell_[i] >= 0) {
                bin.cell[bin.count] = drag_cell_[i];
                bin.dx[bin.count++] = dx;
            }
        }

        if (floor) {
            const double overlap = ri - z[i];
            if (overlap > 0.0) {
                const ContactForce cf = floor_contact(i, overlap, update_history);
                f0 += cf.force.x;
                f1 += cf.force.y;
                f2 += cf.force.z;
                t0 -= ri * cf.n_x_ft.x;
                t1 -= ri * cf.n_x_ft.y;
                t2 -= ri * cf.n_x_ft.z;
                ground[i & 7] += cf.force.x;
                nc = 1;
            } else if (update_history) {
                double* xs = &floor_history[3 * (size_t)i];
                xs[0] = xs[1] = xs[2] = 0.0;
            }
        }

        f0 += row[kRowFx];
        f1 += row[kRowFy];
        f2 += row[kRowFz];
        nc += (int)row[kRowContacts];
        ground[i & 7] += row[kRowGroundFx];
        t0 -= ri * row[kRowNx];  // SI Eq. 6
        t1 -= ri * row[kRowNy];
        t2 -= ri * row[kRowNz];
        if (!kick_next) {  // else nothing reads them before the next pass (GrainPassArgs)
            fx[i] = f0;
            fy[i] = f1;
            fz[i] = f2;
            tx[i] = t0;
            ty[i] = t1;
            tz[i] = t2;
        }
        contacts[i] = nc;
        if (kick_h != 0.0) {
            // The second half kick (kick_range, per grain), then hop tracking
            // on the new velocity and contacts: only a grain in flight, or
            // one with no contact, has a hop to track.
            const double hm = kick_h * inv_mass[i], hw = kick_h * inv_inertia[i];
            const auto kick = [&] {
                vx[i] += hm * f0;
                vy[i] += hm * f1;
                vz[i] += hm * f2;
                wx[i] += hw * t0;
                wy[i] += hw * t1;
                wz[i] += hw * t2;
            };
            kick();
            if (airborne[i] || nc == 0) track_hop(i);
            if (kick_next) kick();  // the next step's first half kick (kick_range)
        }
    }
    if (hi > lo) end_block((hi - 1) / kSumBlock);
    if (bins) *bins = bin;
}

void System::compute_forces(bool update_history, bool finish_step, bool kick_next) {
    const double* x = pos.data();
    const double* y = x + n;
    const double* z = y + n;
    const double* vx = vel.data();
    const double* vy = vx + n;
    const double* vz = vy + n;
    const double* wx = omega.data();
    const double* wy = wx + n;
    const double* wz = wy + n;
    const auto& cp = params.contact;
    const bool rest = cp.use_restitution;
    // Damping of a contact from its coefficient (see fill_pair_coefficients).
    const double cn_scale = rest ? 1.0 : cp.gamma_n, ct_scale = rest ? 1.0 : cp.gamma_t;
    const double dt = update_history ? params.dt : 0.0;  // history increment v_t dt

    const int64_t e = neighbors.entries();
    // Rows for the grains [lo, hi) of each partition, one block after another.
    // They are all zero here, so the blocks may move when the list changes.
    int64_t row_count = 0;
    for (int p = 0; p < NeighborList::kPartitions; ++p) {
        row_offset_[p] = row_count;
        row_count += neighbors.partitions[p].hi - neighbors.partitions[p].lo;
    }
    const size_t row_doubles = (size_t)kRowWidth * (row_count + 1);
    if (row_storage_.size() < row_doubles) row_storage_.assign(row_doubles, 0.0);
    // The set-up evaluation must not advance the history (as LAMMPS, shearupdate = 0).
    std::vector<double> history_scratch(update_history ? 0 : 3 * (size_t)e);
    const PairKernelArgs pk{x, y, z, vx, vy, vz, wx, wy, wz, radius.data(),
                            neighbors.owner.data(), neighbors.index.data(),
                            neighbors.to_frozen.data(), neighbors.pair_coef.data(), e,
                            params.lx, params.ly, cp.kn, cp.kt, cp.mu, cn_scale, ct_scale, dt,
                            neighbors.history.data(),
                            update_history ? neighbors.history.data() : history_scratch.data(), n,
                            n / std::max(1, max_threads()) >= kPrefetchFromGrains ? kPrefetchAhead : 0,
                            neighbors.slid.data()};

    const bool wind_on = params.wind.enabled;
    const int fb = params.wind.feedback_period;
    const bool binning = wind_on && params.wind.feedback && ((steps + 1) % fb == 0);
    const int blocks = (n + kSumBlock - 1) / kSumBlock;
    block_sums_.resize(2 * (size_t)blocks);  // each pass writes every block's sums
    const BlockSums sums{block_sums_.data(), block_sums_.data() + blocks};
    std::vector<DragBins> bins(binning ? max_threads() : 0);
    std::vector<int> tops(bins.size(), -1);  // each thread's highest wind cell of a grain
    if (binning && binned_cell_.size() != (size_t)n) {
        binned_cell_.resize(n);
        binned_dx_.resize(n);
    }
    if (finish_step) {
        ++steps;
        time = steps * params.dt;
    }

    // Two passes (overlapping pairs first) when most listed pairs were apart
    // in the last force pass, as in saltation with its long list; the
    // result is the same either way.
    const bool two_pass = last_overlaps_ >= 0 && 5 * last_overlaps_ < 3 * e;  // fewer than 60 %
    if (two_pass) overlap_list_.resize(e);
    const double kick_h = finish_step ? 0.5 * params.dt : 0.0;  // the second half kick
    // With the next step's first half kick, also its drift (grain_pass.hpp).
    const bool drift_exact = kick_next && drift_is_exact();
    const KickDriftArgs drift = drift_args(drift_exact);
    // The AVX-512 and AVX2 variants sum the grains 8 or 4 at a time (grain_pass.hpp).
    const int width = grain_pass_width();
    const bool vector_grains = width > 1;
    constexpr int kParts = NeighborList::kPartitions;
    static_assert(kParts <= kMaxRowPartitions, "the vector grain passes hold a row base per partition");
    double* part_rows[kParts];
    int part_lo[kParts], part_hi[kParts];
    for (int p = 0; p < kParts; ++p) {
        part_rows[p] = partition_rows(p);
        part_lo[p] = neighbors.partitions[p].lo;
        part_hi[p] = neighbors.partitions[p].hi;
    }
    const DragArgs drag{drag_a_.data(), drag_k_.data(), wind.h0, params.wind.dz, wind.cells(), this,
                        &System::wind_velocity_of};
    if (wind_on && !vector_grains) {  // the scalar pass's (prepare_drag)
        drag_rx_.resize(n);
        drag_fac_.resize(n);
        drag_cell_.resize(n);
    }
    const GrainPassArgs grains{z, mass.data(), radius.data(), inv_mass.data(), inv_inertia.data(),
                               vel.data(), vel.data() + n, vel.data() + 2 * (size_t)n,
                               omega.data(), omega.data() + n, omega.data() + 2 * (size_t)n,
                               force.data(), force.data() + n, force.data() + 2 * (size_t)n,
                               torque.data(), torque.data() + n, torque.data() + 2 * (size_t)n,
                               frozen.data(), airborne.data(), contacts.data(), floor_history.data(),
                               kParts, part_rows, part_lo, part_hi, params.gravity,
                               params.viscous_damping, params.floor, update_history,
                               kick_h, kick_next, kick_next ? &drift : nullptr,
                               wind_on ? &drag : nullptr, cp.kn, cp.kt, cp.mu, dt, damping_law_, this,
                               &System::track_hop_of, &System::floor_contact_of};
    int64_t overlaps = 0;
    double moved = 0.0;  // the drift's result (kick_and_drift)
    const int64_t pass = ++force_pass_;
#pragma omp parallel reduction(+ : overlaps) reduction(max : moved)
    {
        const int tid = thread_id(), nth = num_threads();
        int lo, hi;  // this thread's grains in phase 2
        grain_range(n, tid, nth, lo, hi);
        const auto reaches_other_threads = [&](const NeighborList::Partition& part) {
            return part.lo < part.hi && (part.lo < lo || part.hi > hi);
        };
        // Phase 1: every list entry (pair_kernel.hpp), partition by partition;
        // each thread takes consecutive partitions, whose grains are mostly
        // the ones it sums next. First those whose rows reach other threads'
        // grains, since those threads wait for them (phase 2); each
        // partition's rows are its own, so the order changes no sum.
        const int p_first = kParts * tid / nth, p_end = kParts * (tid + 1) / nth;
        for (const bool shared : {true, false}) {
            for (int p = p_first; p < p_end; ++p) {
                const NeighborList::Partition& part = neighbors.partitions[p];
                if (reaches_other_threads(part) != shared) continue;
                if (two_pass) {
                    int32_t* list = overlap_list_.data() + part.k0;
                    const int64_t count = pair_overlaps(pk, part.k0, part.k1, list);
                    pair_forces_listed(pk, list, count, partition_rows(p), part.lo);
                    overlaps += count;
                } else {
                    overlaps += pair_forces(pk, part.k0, part.k1, partition_rows(p), part.lo);
                }
                __atomic_store_n(&partition_done_[p], pass, __ATOMIC_RELEASE);
            }
        }
        // Phase 2: the per-grain totals (sum_forces), once every partition
        // whose rows reach this thread's grains is done. Only those read
        // these grains' state, which the totals then change (the kicks); the
        // others may still run.
        for (int p = 0; p < kParts; ++p) {
            if (p >= p_first && p < p_end) continue;
            const NeighborList::Partition& part = neighbors.partitions[p];
            if (part.lo >= part.hi || part.hi <= lo || part.lo >= hi) continue;
            wait_until_equal(&partition_done_[p], pass);
        }
        DragBins* bin = nullptr;
        if (binning) {
            bin = &bins[tid];
            *bin = {binned_cell_.data() + lo, binned_dx_.data() + lo, 0};
        }
        int top = -1;
        if (width == 8) {
            top = sum_forces_avx512(grains, lo, hi, bin, sums, moved);
        } else if (width == 4) {
            top = sum_forces_avx2(grains, lo, hi, bin, sums, moved);
        } else {
            const bool damped = params.viscous_damping != 0.0;
            if (wind_on) {
                top = prepare_drag(lo, hi, binning);
                if (damped) sum_forces<true, true>(lo, hi, update_history, kick_h, kick_next, bin, sums);
                else sum_forces<true, false>(lo, hi, update_history, kick_h, kick_next, bin, sums);
            } else if (damped) {
                sum_forces<false, true>(lo, hi, update_history, kick_h, kick_next, bin, sums);
            } else {
                sum_forces<false, false>(lo, hi, update_history, kick_h, kick_next, bin, sums);
            }
            if (kick_next) moved = drift_range(lo, hi, drift_exact);
        }
        if (binning) tops[tid] = top;
    }
    if (kick_next) next_excess_ = excess_after_drift(drift_exact, moved);
    last_drag_x = last_ground_x = 0.0;
    for (int b = 0; b < blocks; ++b) {  // in block order (grain_pass.hpp)
        last_drag_x += sums.drag[b];
        last_ground_x += sums.ground[b];
    }
    last_overlaps_ = overlaps;
    if (binning) {
        bin_drag(bins, *std::max_element(tops.begin(), tops.end()));
        const double tr = params.wind.relaxation_time;
        const double w = tr > 0.0 ? std::min(1.0, fb * params.dt / tr) : 1.0;
        wind.reduce_drag_histogram(w);
        wind.integrate_profile();
    }
}

void System::bin_drag(const std::vector<DragBins>& bins, int top) {
    double* hist = wind.drag_hist.data();
    std::fill(hist, hist + wind.hist_top + 1, 0.0);  // zero above the last top already
    for (const DragBins& b : bins)
        for (int k = 0; k < b.count; ++k) hist[b.cell[k]] += b.dx[k];
    wind.hist_top = top;
}

int System::threads() const {
    const int most = max_threads(), per = params.grains_per_thread;
    return per > 0 ? std::clamp(n / per, 1, most) : most;
}

void System::advance(int64_t n_steps) {
#ifdef _OPENMP
    // This call's parallel regions on threads() threads; the caller's
    // setting back on return.
    struct Restore {
        int threads;
        ~Restore() { omp_set_num_threads(threads); }
    } restore{omp_get_max_threads()};
    omp_set_num_threads(threads());
#endif
    const auto& mp = params.measure;
    // The force pass also does the next step's first half kick, except before
    // a step that ends with a measurement (which needs the full-step
    // velocities) and after the last.
    bool kicked = false;
    for (int64_t s = 0; s < n_steps; ++s) {
        rebuild_if_moved(kicked ? next_excess_ : kick_and_drift());
        const int64_t step = steps + 1;  // the number of this step
        const bool bed_height = params.wind.enabled && step % params.wind.bed_height_period == 0;
        const bool scalars = step % mp.sample_period == 0, profiles = step % mp.profile_period == 0;
        kicked = s + 1 < n_steps && !(bed_height || scalars || profiles);
        compute_forces(true, true, kicked);  // and the second half kick and hop tracking
        if (bed_height) update_bed_height();
        if (scalars) sample_scalars();
        if (profiles) sample_profiles();
    }
}

void System::track_hop_of(void* system, int i) { static_cast<System*>(system)->track_hop(i); }

ContactForce System::floor_contact_of(void* system, int i, double overlap, bool update_history) {
    return static_cast<System*>(system)->floor_contact(i, overlap, update_history);
}

double System::wind_velocity_of(const void* system, double z, int cell) {
    return static_cast<const System*>(system)->wind.velocity_in(z, cell);
}

void System::track_hop(int i) {
    // A hop starts when a grain loses its last contact and ends when it makes
    // a new one (SI §S4). The impact velocity is the last free-flight velocity.
    const size_t n3 = (size_t)n;
    const double vx = vel[i], vz = vel[2 * n3 + i];
    double* lo = &liftoff[6 * (size_t)i];  // t, u_up, v_up, x_unwrapped, u_last, v_last
    const bool free = contacts[i] == 0;
    if (airborne[i]) {
        if (free) {
            lo[4] = vx;
            lo[5] = vz;
            return;
        }
        airborne[i] = 0;
        const double d = 2.0 * radius[i];
        if (lo[2] > 0.0 && lo[2] * lo[2] >= params.measure.hop_min_vz2_over_gd * params.gravity * d) {
            const double xu = pos[i] + image_x[i] * params.lx;
            const double ev[7] = {lo[0], lo[1], lo[2], lo[4], lo[5], xu - lo[3], d};
#pragma omp critical(hops)
            acc.hops.insert(acc.hops.end(), ev, ev + 7);
        }
    } else if (free) {
        airborne[i] = 1;
        lo[0] = time;
        lo[1] = lo[4] = vx;
        lo[2] = lo[5] = vz;
        lo[3] = pos[i] + image_x[i] * params.lx;
    }
}

void System::sample_scalars() {
    const double* vx = vel.data();
    const double* z = pos.data() + 2 * (size_t)n;
    const double h0 = wind.h0;
    // Summed by blocks of kSumBlock grains, the blocks in order, so that the
    // sums do not depend on the thread count (grain_pass.hpp).
    const int blocks = (n + kSumBlock - 1) / kSumBlock;
    struct Sums {
        double mom = 0.0, am = 0.0, ac = 0.0;  // x-momentum, airborne mass and count
    };
    std::vector<Sums> part(blocks);
#pragma omp parallel for schedule(static)
    for (int b = 0; b < blocks; ++b) {
        Sums p;
        for (int i = b * kSumBlock; i < std::min(n, (b + 1) * kSumBlock); ++i) {
            if (frozen[i]) continue;
            p.mom += mass[i] * vx[i];
            if (contacts[i] == 0 && z[i] > h0) {
                p.am += mass[i];
                p.ac += 1.0;
            }
        }
        part[b] = p;
    }
    double mom = 0.0, am = 0.0, ac = 0.0;
    for (const Sums& p : part) {
        mom += p.mom;
        am += p.am;
        ac += p.ac;
    }
    const double area = params.lx * params.ly;
    const double q = mom / area;  // SI Eq. 8
    acc.samples += 1;
    acc.flux += q;
    acc.flux2 += q * q;
    acc.airborne_mass += am / area;
    acc.airborne_count += ac;
    acc.drag_x += last_drag_x;
    acc.ground_x += last_ground_x;
    if (params.wind.enabled) {
        const double ut = wind.u_tau_cell[0];
        acc.fluid_stress_bed += params.wind.rho_f * ut * ut;
        acc.tau_p_bed += wind.tau_p_node[0];
    }
}

void System::sample_profiles() {
    const double* vx = vel.data();
    const double* z = pos.data() + 2 * (size_t)n;
    const double dzb = params.measure.profile_dz;
    const int bins = (int)acc.mass.size();
    for (int i = 0; i < n; ++i) {
        if (frozen[i]) continue;
        const int b = (int)std::floor(z[i] / dzb);
        if (b < 0 || b >= bins) continue;
        acc.solid_volume[b] += 4.0 / 3.0 * M_PI * radius[i] * radius[i] * radius[i];
        acc.mass[b] += mass[i];
        acc.momentum_x[b] += mass[i] * vx[i];
    }
    if (params.wind.enabled) {
        wind.complete_profile();  // u at every height, not only near the grains
        for (int b = 0; b < bins; ++b) {
            const double zc = (b + 0.5) * dzb;
            acc.wind_u[b] += wind.velocity(zc);
            const int c = wind.cell_of(zc);
            if (c >= 0) {
                const double w = (zc - wind.h0) / wind.p.dz - c;
                acc.tau_p[b] += (1.0 - w) * wind.tau_p_node[c] + w * wind.tau_p_node[c + 1];
            } else {
                acc.tau_p[b] += wind.tau_p_node[0];
            }
        }
    }
    acc.profile_samples += 1;
}

void System::update_bed_height() {
    // h0: top of the granular surface, where the solid fraction of slow grains
    // (|v| < slow_fraction u*, frozen grains included) falls below
    // bed_solid_fraction; linear interpolation between bin centres.
    const auto& wp = params.wind;
    const double bin = wp.h0_bin;
    const double vslow = wp.slow_fraction * wp.ustar;
    double zmax = 0.0;
    for (int i = 0; i < n; ++i) zmax = std::max(zmax, pos[2 * (size_t)n + i]);
    const int bins = std::max(1, (int)std::ceil(zmax / bin) + 1);
    std::vector<double> vol(bins, 0.0);
    for (int i = 0; i < n; ++i) {
        const double zi = pos[2 * (size_t)n + i];
        if (zi < 0.0) continue;
        bool slow = frozen[i];
        if (!slow) {
            const double v2 = vel[i] * vel[i] + vel[n + i] * vel[n + i] +
                              vel[2 * (size_t)n + i] * vel[2 * (size_t)n + i];
            slow = vslow > 0.0 ? v2 < vslow * vslow : true;
        }
        if (!slow) continue;
        vol[(int)(zi / bin)] += 4.0 / 3.0 * M_PI * radius[i] * radius[i] * radius[i];
    }
    const double cell_volume = params.lx * params.ly * bin;
    double h = wind.ground_height;
    for (int b = bins - 1; b >= 0; --b) {
        const double f = vol[b] / cell_volume;
        if (f >= wp.bed_solid_fraction) {
            const double fu = b + 1 < bins ? vol[b + 1] / cell_volume : 0.0;
            h = (b + 0.5) * bin + (f - wp.bed_solid_fraction) / (f - fu) * bin;
            break;
        }
    }
    wind.h0 = std::max(h, wind.ground_height);
    if (params.wind.enabled && !params.wind.feedback) wind.reset_profile();
}

void System::add_grains(const std::vector<double>& pos_rows, const std::vector<double>& vel_rows,
                        const std::vector<double>& rad, double density) {
    const int m = (int)rad.size();
    require(pos_rows.size() == 3 * (size_t)m && vel_rows.size() == 3 * (size_t)m,
            "positions and velocities must have shape (M, 3)");
    require(density > 0, "density must be > 0");
    const int n_old = n;
    const int n_new = n + m;
    auto grow = [&](AlignedVector<double>& a, const double* rows) {
        AlignedVector<double> b(3 * (size_t)n_new, 0.0);
        for (int c = 0; c < 3; ++c) {
            std::copy(a.begin() + (size_t)c * n_old, a.begin() + (size_t)(c + 1) * n_old,
                      b.begin() + (size_t)c * n_new);
            if (rows)
                for (int i = 0; i < m; ++i) b[(size_t)c * n_new + n_old + i] = rows[3 * i + c];
        }
        a.swap(b);
    };
    grow(pos, pos_rows.data());
    grow(vel, vel_rows.data());
    grow(omega, nullptr);
    grow(force, nullptr);
    grow(torque, nullptr);
    for (int i = 0; i < m; ++i) {
        require(rad[i] > 0 && std::isfinite(rad[i]), "radius must be > 0 and finite");
        radius.push_back(rad[i]);
        mass.push_back(density * 4.0 / 3.0 * M_PI * rad[i] * rad[i] * rad[i]);
        frozen.push_back(0);
    }
    n = n_new;
    if (!grain_id.empty())
        for (int i = n_old; i < n; ++i) grain_id.push_back(i);  // new grains keep their slots
    resize_per_grain();
    // New grains start in free air: their force is gravity alone until the next step.
    for (int i = n_old; i < n; ++i) force[2 * (size_t)n + i] = -mass[i] * params.gravity;
    neighbors.ref_pos.clear();  // force a rebuild (history of old grains is carried)
    ensure_neighbors();
}

void System::store_in_order(const std::vector<int32_t>& ids) {
    require(ids.size() == (size_t)n, "order must hold each grain index 0..N-1 once");
    std::vector<int32_t> slot_of_id(n, -1);  // the current slot of each original index
    for (int s = 0; s < n; ++s) slot_of_id[grain_id.empty() ? s : grain_id[s]] = s;
    std::vector<int32_t> from(n), slot(n, -1);  // new slot s holds old slot from[s]; slot: the inverse
    for (int s = 0; s < n; ++s) {
        const int32_t id = ids[s];
        require(id >= 0 && id < n && slot[slot_of_id[id]] < 0, "order must hold each grain index 0..N-1 once");
        from[s] = slot_of_id[id];
        slot[from[s]] = s;
    }
    // Per-grain arrays: `blocks` blocks of n rows of `width` values (SoA: 3 x 1,
    // rows: 1 x w). The drag's scratch arrays are not among them: each force
    // pass fills them before it reads them.
    const auto permute = [&](auto& a, int blocks, int width) {
        if (a.size() != (size_t)blocks * n * width) return;  // not in use
        auto b = a;
        for (int c = 0; c < blocks; ++c)
            for (int s = 0; s < n; ++s)
                for (int w = 0; w < width; ++w)
                    b[((size_t)c * n + s) * width + w] = a[((size_t)c * n + from[s]) * width + w];
        a.swap(b);
    };
    for (auto* v : {&pos, &vel, &omega, &force, &torque}) permute(*v, 3, 1);
    for (auto* v : {&radius, &mass, &inv_mass, &inv_inertia, &drag_a_, &drag_k_}) permute(*v, 1, 1);
    permute(floor_history, 1, 3);
    permute(liftoff, 1, 6);
    permute(frozen, 1, 1);
    permute(airborne, 1, 1);
    permute(contacts, 1, 1);
    permute(image_x, 1, 1);
    grain_id.assign(ids.begin(), ids.end());
    neighbors.renumber(n, slot.data(), frozen.data());
    neighbors.index_pairs(n, frozen.data());
    fill_pair_coefficients();
}

double System::kinetic_energy() const {
    double e = 0.0;
    for (int i = 0; i < n; ++i) {
        if (frozen[i]) continue;
        double v2 = 0.0, w2 = 0.0;
        for (int c = 0; c < 3; ++c) {
            v2 += vel[(size_t)c * n + i] * vel[(size_t)c * n + i];
            w2 += omega[(size_t)c * n + i] * omega[(size_t)c * n + i];
        }
        e += 0.5 * mass[i] * v2 + 0.5 * w2 / inv_inertia[i];
    }
    return e;
}

double System::potential_energy() const {
    // Springs: 1/2 kn overlap^2 + 1/2 kt |xi|^2, each pair once (half list).
    const double kn = params.contact.kn, kt = params.contact.kt;
    const double* x = pos.data();
    const double* y = x + n;
    const double* z = y + n;
    double e = 0.0;
    for (int i = 0; i < n; ++i) {
        if (frozen[i]) continue;
        if (params.floor && radius[i] > z[i]) {
            const double o = radius[i] - z[i];
            const double* xi = &floor_history[3 * (size_t)i];
            e += 0.5 * kn * o * o + 0.5 * kt * (xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]);
        }
        for (int64_t k = neighbors.start[i]; k < neighbors.start[i + 1]; ++k) {
            const int j = neighbors.index[k];
            const double dx = min_image(x[i] - x[j], params.lx);
            const double dy = min_image(y[i] - y[j], params.ly);
            const double dz = z[i] - z[j];
            const double o = radius[i] + radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
            if (o <= 0) continue;
            const double* h = neighbors.history.data();
            const int64_t ne = neighbors.entries();
            const double hx = h[k], hy = h[ne + k], hz = h[2 * ne + k];
            e += 0.5 * kn * o * o + 0.5 * kt * (hx * hx + hy * hy + hz * hz);
        }
    }
    return e;
}

size_t System::memory_bytes() const {
    size_t b = 0;
    for (const auto* v : {&pos, &vel, &omega, &force, &torque, &radius, &mass, &inv_mass,
                          &inv_inertia, &floor_history, &drag_a_, &drag_k_, &drag_rx_, &drag_fac_,
                          &binned_dx_, &block_sums_})
        b += v->capacity() * sizeof(double);
    b += liftoff.capacity() * sizeof(double);
    b += (drag_cell_.capacity() + binned_cell_.capacity()) * sizeof(int32_t);
    b += frozen.capacity() + airborne.capacity();
    b += (contacts.capacity() + image_x.capacity()) * sizeof(int32_t);
    b += row_storage_.capacity() * sizeof(double) + overlap_list_.capacity() * sizeof(int32_t);
    return b + neighbors.memory_bytes();
}

}  // namespace saltation
