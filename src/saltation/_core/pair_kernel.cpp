#include "pair_kernel.hpp"

#include <stdexcept>

#include "pair_kernel_loop.hpp"

namespace saltation {

#ifdef SALTATION_AVX512_KERNEL
void pair_forces_avx512(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first);
#endif
#ifdef SALTATION_AVX2_KERNEL
void pair_forces_avx2(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first);
#endif

namespace {
// One entry per iteration (any CPU).
struct ScalarRowLanes : ScalarLanes {
    static constexpr int W = 1;
    using I = int32_t;
    using O = I;
    static I load_index(const int32_t* p, int) { return *p; }
    static T gather(const double* base, I idx) { return base[idx]; }
    static O owners(const int32_t* p, int) { return *p; }
    static T gather_owners(const double* base, O i) { return base[i]; }
    static I index_of(O i) { return i; }
    static T load(const double* p, int) { return *p; }
    static void store(double* p, int, T v) { *p = v; }
    static M load_flags(const uint8_t* p, int) { return *p != 0; }
    static void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int, int first) {
        double* ri = rows + (size_t)kRowWidth * (i - first);
        double* rj = rows + (size_t)kRowWidth * (j - first);
        for (int c = 0; c < kRowWidth; ++c) ri[c] += v[c];
        for (int c = kRowFx; c <= kRowFz; ++c) rj[c] -= v[c];  // Newton III
        for (int c = kRowNx; c <= kRowContacts; ++c) rj[c] += v[c];
    }
};

void pair_forces_scalar(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first) {
    pair_rows<ScalarRowLanes>(a, k0, k1, rows, first);
}

using Kernel = void (*)(const PairKernelArgs&, int64_t, int64_t, double*, int);
struct Variant {
    const char* name;
    Kernel kernel;
    bool runs;  // this CPU has the instructions
};

std::vector<Variant> variants() {
    std::vector<Variant> v;
#ifdef SALTATION_AVX512_KERNEL
    // AVX-512 F, DQ, BW and VL: the x86-64-v4 level the kernel is built for.
    v.push_back({"avx512", pair_forces_avx512,
                 __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                     __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl")});
#endif
#ifdef SALTATION_AVX2_KERNEL
    v.push_back({"avx2", pair_forces_avx2,
                 __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")});
#endif
    v.push_back({"scalar", pair_forces_scalar, true});
    return v;
}

const Variant* find_variant(const std::string& name) {
    static const std::vector<Variant> all = variants();
    for (const Variant& v : all)
        if (v.runs && (name.empty() || name == v.name)) return &v;
    return nullptr;
}

const Variant* chosen = find_variant("");  // the widest this CPU runs
}  // namespace

void pair_forces(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first) {
    chosen->kernel(a, k0, k1, rows, first);
}

std::vector<std::string> pair_kernel_variants() {
    std::vector<std::string> names;
    for (const Variant& v : variants())
        if (v.runs) names.push_back(v.name);
    return names;
}

std::string pair_kernel_variant() { return chosen->name; }

void set_pair_kernel_variant(const std::string& name) {
    const Variant* v = name.empty() ? nullptr : find_variant(name);
    if (!v) {
        std::string ok;
        for (const std::string& n : pair_kernel_variants()) ok += (ok.empty() ? "" : ", ") + n;
        throw std::invalid_argument("pair kernel '" + name + "' cannot run here; this CPU runs: " + ok);
    }
    chosen = v;
}

}  // namespace saltation
