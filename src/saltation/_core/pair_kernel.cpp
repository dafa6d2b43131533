#include "pair_kernel.hpp"

#include <chrono>
#include <cstring>
#include <stdexcept>

#include "aligned.hpp"
#include "pair_kernel_loop.hpp"

namespace saltation {

#ifdef SALTATION_AVX512_KERNEL
extern const PairKernelFunctions pair_kernel_avx512, pair_kernel_avx512_loads;  // pair_kernel_avx512.cpp
#endif
#ifdef SALTATION_AVX2_KERNEL
extern const PairKernelFunctions pair_kernel_avx2, pair_kernel_avx2_loads;  // pair_kernel_avx2.cpp
#endif

namespace {
// One entry per iteration (any CPU).
struct ScalarRowLanes : ScalarLanes {
    static constexpr int W = 1;
    static constexpr bool kOneDivision = false;  // pair_rows
    static constexpr bool kKinematicsFromSeparation = false;
    static constexpr bool kPredictsSliding = false;  // pair_rows: no faster (item 31)
    using I = int32_t;
    using O = I;
    static I load_index(const int32_t* p, int) { return *p; }
    static I gather_index(const int32_t* base, I k) { return base[k]; }
    static T gather(const double* base, I idx) { return base[idx]; }
    static O owners(I idx, int, int) { return idx; }
    static T gather_owners(const double* base, O i) { return base[i]; }
    static I index_of(O i) { return i; }
    static T load(const double* p, int) { return *p; }
    static void store(double* p, int, T v) { *p = v; }
    static void scatter(double* base, I k, int, T v) { base[k] = v; }
    static void store_where(double* p, M where, int, T v) {
        if (where) *p = v;
    }
    static M load_flags(const uint8_t* p, int) { return *p != 0; }
    static M gather_flags(const uint8_t* base, I k) { return base[k] != 0; }
    static int count_true(M c, int) { return c ? 1 : 0; }
    static int compress(int32_t* out, int64_t k, M keep, int) {
        *out = (int32_t)k;
        return keep ? 1 : 0;
    }
    static void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int, int first) {
        double* ri = rows + (size_t)kRowWidth * (i - first);
        double* rj = rows + (size_t)kRowWidth * (j - first);
        for (int c = 0; c < kRowWidth; ++c) ri[c] += v[c];
        for (int c = kRowFx; c <= kRowFz; ++c) rj[c] -= v[c];  // Newton III
        for (int c = kRowNx; c <= kRowContacts; ++c) rj[c] += v[c];
    }
};

struct Variant {
    const char* name;
    const PairKernelFunctions* kernel;
    bool runs;  // this CPU has the instructions
};

std::vector<Variant> variants() {
    std::vector<Variant> v;
#ifdef SALTATION_AVX512_KERNEL
    // AVX-512 F, DQ, BW and VL: the x86-64-v4 level the kernel is built for.
    const bool v4 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                    __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
    v.push_back({"avx512", &pair_kernel_avx512, v4});
    v.push_back({"avx512_loads", &pair_kernel_avx512_loads, v4});
#endif
#ifdef SALTATION_AVX2_KERNEL
    const bool v3 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    v.push_back({"avx2", &pair_kernel_avx2, v3});
    v.push_back({"avx2_loads", &pair_kernel_avx2_loads, v3});
#endif
    v.push_back({"scalar", &PairKernelOf<ScalarRowLanes>::functions, true});
    return v;
}

const Variant* find_variant(const std::string& name) {
    static const std::vector<Variant> all = variants();
    for (const Variant& v : all)
        if (v.runs && (name.empty() || name == v.name)) return &v;
    return nullptr;
}

// The start-up probe's bed (time_kernel_forms): a cubic lattice of 10 x 10 x
// 10 grains 2e-4 m across at 0.98 of a diameter, each moved by up to 1 % of
// it and given a velocity and spin, with its 3 lattice neighbours ahead of
// it listed (2 700 entries, all overlapping; about 0.3 MB in all, within a
// core's L2 as a partition's state is in a step).
struct ProbeBed {
    static constexpr int kSide = 10, kGrains = kSide * kSide * kSide;
    std::vector<double> state = std::vector<double>(10 * (size_t)kGrains);  // x..wz, radius
    std::vector<int32_t> owner, index;
    std::vector<uint8_t> to_frozen, slid;
    std::vector<double> coef, history_in, history_out;
    AlignedVector<double> rows = AlignedVector<double>((size_t)kRowWidth * (kGrains + 1));
    PairKernelArgs args{};

    ProbeBed() {
        constexpr double d = 2e-4, spacing = 0.98 * d;
        uint64_t seed = 12345;
        const auto uniform = [&seed] {  // in [-1, 1), a 64-bit LCG
            seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
            return (double)(seed >> 11) * 0x1p-52 - 1.0;
        };
        const auto at = [](int ix, int iy, int iz) { return (iz * kSide + iy) * kSide + ix; };
        for (int iz = 0; iz < kSide; ++iz)
            for (int iy = 0; iy < kSide; ++iy)
                for (int ix = 0; ix < kSide; ++ix) {
                    const int g = at(ix, iy, iz);
                    const int cell[3] = {ix, iy, iz};
                    for (int c = 0; c < 3; ++c) {
                        state[c * (size_t)kGrains + g] = spacing * (cell[c] + 0.5) + 0.01 * d * uniform();
                        state[(3 + c) * (size_t)kGrains + g] = 0.01 * uniform();  // m/s
                        state[(6 + c) * (size_t)kGrains + g] = 10.0 * uniform();  // rad/s
                    }
                    state[9 * (size_t)kGrains + g] = 0.5 * d;
                    if (ix + 1 < kSide) owner.push_back(g), index.push_back(at(ix + 1, iy, iz));
                    if (iy + 1 < kSide) owner.push_back(g), index.push_back(at(ix, iy + 1, iz));
                    if (iz + 1 < kSide) owner.push_back(g), index.push_back(at(ix, iy, iz + 1));
                }
        const int64_t e = (int64_t)owner.size();
        to_frozen.assign(e + 4, 0);  // with the padding PairKernelArgs asks for
        coef.assign(e, 5.5e-9);      // m_eff (kg) of two grains of quartz
        history_in.assign(3 * e, 0.0);
        history_out.assign(3 * e, 0.0);
        slid.assign(e, 0);
        const double* q = state.data();
        const size_t n = kGrains;
        args = {q, q + n, q + 2 * n, q + 3 * n, q + 4 * n, q + 5 * n, q + 6 * n, q + 7 * n, q + 8 * n,
                q + 9 * n, owner.data(), index.data(), to_frozen.data(), coef.data(), e,
                1.0, 1.0, 1e3, 1e3, 0.5, 1e4, 1e4, 1e-6, history_in.data(), history_out.data(),
                kGrains, 0, slid.data()};
    }
};

// ns per entry of a kernel's two forms on the probe bed: the best of 7
// rounds of 4 passes each, the forms alternating round by round.
KernelFormTimes time_kernel_forms(const PairKernelFunctions& gathers, const PairKernelFunctions& loads) {
    ProbeBed bed;
    double best[2] = {1e30, 1e30};
    for (int round = 0; round < 7; ++round)
        for (int f = 0; f < 2; ++f) {
            const PairKernelFunctions& k = f == 0 ? gathers : loads;
            const auto t0 = std::chrono::steady_clock::now();
            for (int pass = 0; pass < 4; ++pass) k.range(bed.args, 0, bed.args.entries, bed.rows.data(), 0);
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            best[f] = std::min(best[f], s);
        }
    const double per_entry = 1e9 / (4.0 * bed.args.entries);
    return {best[0] * per_entry, best[1] * per_entry};
}

// The widest variant this CPU runs; of an AVX-512 or AVX2 pair, the form
// that ran the probe bed faster. The two forms give the same results to the
// bit; which reads partners faster in the kernel depends on the CPU: the
// gathers on sessions 1-12's Intel host, the loads on session 13's (whose
// microcode against Gather Data Sampling slows gathers) and on AMD's Zen 1
// and Zen 3, where a gather is microcoded (docs/benchmarks/README.md, items
// 20, 21 and 26). The probe times the whole kernel, not the reads alone:
// on Zen 3 those were as fast with gathers as with loads, the kernel 1.27x
// slower with gathers.
const Variant* default_variant() {
    const Variant* v = find_variant("");
    if (const Variant* loads = find_variant(std::string(v->name) + "_loads")) {
        const KernelFormTimes t = time_kernel_forms(*v->kernel, *loads->kernel);
        if (t.loads_ns < t.gather_ns) v = loads;
    }
    return v;
}

const Variant* const default_choice = default_variant();
const Variant* chosen = default_choice;
}  // namespace

int64_t pair_forces(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first) {
    return chosen->kernel->range(a, k0, k1, rows, first);
}

int64_t pair_overlaps(const PairKernelArgs& a, int64_t k0, int64_t k1, int32_t* out) {
    return chosen->kernel->overlaps(a, k0, k1, out);
}

void pair_forces_listed(const PairKernelArgs& a, const int32_t* list, int64_t count, double* rows,
                        int first) {
    chosen->kernel->listed(a, list, count, rows, first);
}

KernelFormTimes kernel_form_times(const std::string& isa) {
    const Variant* g = find_variant(isa);
    const Variant* l = find_variant(isa + "_loads");
    if (isa.empty() || !g || !l)
        throw std::invalid_argument("kernel_form_times: isa must be avx512 or avx2 and run on this CPU, not '" +
                                    isa + "'");
    return time_kernel_forms(*g->kernel, *l->kernel);
}

std::vector<std::string> pair_kernel_variants() {
    std::vector<std::string> names;
    for (const Variant& v : variants())
        if (v.runs) names.push_back(v.name);
    return names;
}

std::string pair_kernel_variant() { return chosen->name; }

namespace {
bool vector_grains_allowed = true;
}

void set_vector_grain_pass(bool on) { vector_grains_allowed = on; }

int grain_pass_width() {
    if (!vector_grains_allowed) return 1;
    if (std::strncmp(chosen->name, "avx512", 6) == 0) return 8;
    return std::strncmp(chosen->name, "avx2", 4) == 0 ? 4 : 1;
}

bool vector_grain_pass() { return grain_pass_width() == 8; }

void set_pair_kernel_variant(const std::string& name) {
    const Variant* v = name.empty() ? default_choice : find_variant(name);
    if (!v) {
        std::string ok;
        for (const std::string& n : pair_kernel_variants()) ok += (ok.empty() ? "" : ", ") + n;
        throw std::invalid_argument("pair kernel '" + name + "' cannot run here; this CPU runs: " + ok);
    }
    chosen = v;
}

}  // namespace saltation
