#include "pair_kernel.hpp"

#include <cstring>
#include <stdexcept>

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

// The start-up probe of an ISA with a gather and a loads form, or null.
using PartnerReadProbe = PartnerReadTimes (*)();
PartnerReadProbe probe_of(const std::string& isa) {
#ifdef SALTATION_AVX512_KERNEL
    if (isa == "avx512") return time_partner_reads;
#endif
#ifdef SALTATION_AVX2_KERNEL
    if (isa == "avx2") return time_partner_reads_avx2;
#endif
    return nullptr;
}

// The widest variant this CPU runs; of an AVX-512 or AVX2 pair, the form
// that reads partner data at least 20 % faster in the probe (a margin over
// its noise), and where neither does, the form the whole kernel ran faster
// in on that ISA's hosts: the gathers for AVX-512 (sessions 1-12's host),
// the loads for AVX2 (1.31-1.35x on Zen 1, 1.17-1.27x on Zen 3, where the
// probe read as fast with gathers as with loads, 17.2 against 17.6 ns:
// the probe times reads alone, and Zen's gathers also hold up the rest of
// the loop; docs/benchmarks/README.md, item 26).
const Variant* default_variant() {
    const Variant* v = find_variant("");
    if (const PartnerReadProbe probe = probe_of(v->name)) {
        const PartnerReadTimes t = probe();
        const bool loads_unless_gathers_win = std::string(v->name) == "avx2";
        const bool loads = loads_unless_gathers_win ? !(t.gather_ns < 0.8 * t.loads_ns)
                                                    : t.loads_ns < 0.8 * t.gather_ns;
        if (loads) v = find_variant(std::string(v->name) + "_loads");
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

PartnerReadTimes partner_read_times(const std::string& isa) {
    const PartnerReadProbe probe = probe_of(isa);
    if (!probe || !find_variant(isa))
        throw std::invalid_argument("partner_read_times: isa must be avx512 or avx2 and run on this CPU, not '" +
                                    isa + "'");
    return probe();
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

bool vector_grain_pass() { return vector_grains_allowed && std::strncmp(chosen->name, "avx512", 6) == 0; }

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
