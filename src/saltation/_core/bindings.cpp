// Python bindings of the core (nanobind). Getters return fresh numpy arrays
// (copies: safe across add_grains, and cheap next to one time step).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <array>
#include <cstring>

#include "system.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace nb = nanobind;
using namespace nb::literals;
using saltation::System;

namespace {

template <typename T>
using Array = nb::ndarray<nb::numpy, T>;

template <typename T>
nb::object new_array(const T* src, std::initializer_list<size_t> shape) {
    size_t count = 1;
    for (size_t s : shape) count *= s;
    T* data = new T[count > 0 ? count : 1];
    if (count) std::memcpy(data, src, count * sizeof(T));
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
    return nb::cast(Array<T>(data, shape.size(), shape.begin(), owner), nb::rv_policy::move);
}

// The original index of the grain in slot i (System::grain_id).
inline int id_of(const System& s, int i) { return s.grain_id.empty() ? i : s.grain_id[i]; }

// Per-grain values in slot order -> (n,) array in the grains' original order.
template <typename T>
nb::object per_grain(const System& s, const T* stored) {
    std::vector<T> out(s.n);
    for (int i = 0; i < s.n; ++i) out[id_of(s, i)] = stored[i];
    return new_array(out.data(), {(size_t)s.n});
}

// SoA block (x, y, z of n each, slot order) -> (n, 3) array in original order.
nb::object rows_from_soa(const System& s, const saltation::AlignedVector<double>& soa) {
    const int n = s.n;
    std::vector<double> rows(3 * (size_t)n);
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) rows[3 * (size_t)id_of(s, i) + c] = soa[(size_t)c * n + i];
    return new_array(rows.data(), {(size_t)n, 3});
}

using In2 = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
template <typename T>
using In1 = nb::ndarray<const T, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

std::vector<double> rows_vec(const In2& a) { return {a.data(), a.data() + a.shape(0) * 3}; }
template <typename T>
std::vector<T> vec(const In1<T>& a) {
    return {a.data(), a.data() + a.shape(0)};
}

// (n, 3) array in original order -> SoA block in slot order.
void soa_from_rows(System& s, saltation::AlignedVector<double>& soa, const In2& a, const char* name) {
    const int n = s.n;
    if ((int)a.shape(0) != n)
        throw std::invalid_argument(std::string(name) + " must have shape (N, 3) with N grains");
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) soa[(size_t)c * n + i] = a.data()[3 * (size_t)id_of(s, i) + c];
}

template <typename T, typename A>
void assign(std::vector<T, A>& dst, const In1<T>& a, size_t expected, const char* name) {
    if (a.shape(0) != expected)
        throw std::invalid_argument(std::string("state: ") + name + " has the wrong length");
    dst.assign(a.data(), a.data() + a.shape(0));
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "saltation compiled core: DEM of spheres with wind coupling";

    m.def("set_num_threads", [](int k) {
#ifdef _OPENMP
        omp_set_num_threads(k);
#endif
    });
    m.def("pair_kernels", &saltation::pair_kernel_variants,
          "Instruction-set variants of the pair kernel this CPU runs, widest first.");
    m.def("pair_kernel", &saltation::pair_kernel_variant, "The pair kernel variant in use.");
    m.def("vector_grain_pass", &saltation::vector_grain_pass,
          "Whether the kick and drift, the per-grain totals and the neighbour search run 8 "
          "grains at a time (either AVX-512 variant).");
    m.def("grain_pass_width", &saltation::grain_pass_width,
          "Grains the kick and drift, the per-grain totals and the neighbour search's candidate test "
          "take at a time: 8 (AVX-512), 4 (AVX2) or 1 (scalar, or switched off).");
    m.def("set_vector_grain_pass", &saltation::set_vector_grain_pass, "on"_a,
          "Allow (default) or forbid the vectorised per-grain passes; for tests.");
    m.def("set_pair_kernel", &saltation::set_pair_kernel_variant, "name"_a,
          "Use another pair kernel variant (same forces to rounding; for tests and benchmarks); "
          "'' goes back to the one chosen at start-up.");
    m.def("kernel_form_times", [](const std::string& isa) {
            const saltation::KernelFormTimes t = saltation::kernel_form_times(isa);
            return std::make_pair(t.gather_ns, t.loads_ns);
        }, "isa"_a,
        "(gather_ns, loads_ns): ns per entry of the pair kernel's two forms for isa ('avx512' or "
        "'avx2') on a small packed bed, the start-up probe that picks between them.");
    m.def("get_max_threads", []() {
#ifdef _OPENMP
        return omp_get_max_threads();
#else
        return 1;
#endif
    });

    nb::class_<saltation::ContactParams>(m, "ContactParams")
        .def(nb::init<>())
        .def_rw("kn", &saltation::ContactParams::kn)
        .def_rw("kt", &saltation::ContactParams::kt)
        .def_rw("mu", &saltation::ContactParams::mu)
        .def_rw("use_restitution", &saltation::ContactParams::use_restitution)
        .def_rw("restitution", &saltation::ContactParams::restitution)
        .def_rw("gamma_n", &saltation::ContactParams::gamma_n)
        .def_rw("gamma_t", &saltation::ContactParams::gamma_t);

    nb::class_<saltation::WindParams>(m, "WindParams")
        .def(nb::init<>())
        .def_rw("enabled", &saltation::WindParams::enabled)
        .def_rw("feedback", &saltation::WindParams::feedback)
        .def_rw("ustar", &saltation::WindParams::ustar)
        .def_rw("rho_f", &saltation::WindParams::rho_f)
        .def_rw("mu_f", &saltation::WindParams::mu_f)
        .def_rw("kappa", &saltation::WindParams::kappa)
        .def_rw("z0", &saltation::WindParams::z0)
        .def_rw("dz", &saltation::WindParams::dz)
        .def_rw("feedback_period", &saltation::WindParams::feedback_period)
        .def_rw("relaxation_time", &saltation::WindParams::relaxation_time)
        .def_rw("bed_height_period", &saltation::WindParams::bed_height_period)
        .def_rw("slow_fraction", &saltation::WindParams::slow_fraction)
        .def_rw("bed_solid_fraction", &saltation::WindParams::bed_solid_fraction)
        .def_rw("h0_bin", &saltation::WindParams::h0_bin);

    nb::class_<saltation::MeasureParams>(m, "MeasureParams")
        .def(nb::init<>())
        .def_rw("sample_period", &saltation::MeasureParams::sample_period)
        .def_rw("profile_period", &saltation::MeasureParams::profile_period)
        .def_rw("profile_dz", &saltation::MeasureParams::profile_dz)
        .def_rw("hop_min_vz2_over_gd", &saltation::MeasureParams::hop_min_vz2_over_gd);

    nb::class_<saltation::SystemParams>(m, "SystemParams")
        .def(nb::init<>())
        .def_rw("lx", &saltation::SystemParams::lx)
        .def_rw("ly", &saltation::SystemParams::ly)
        .def_rw("lz", &saltation::SystemParams::lz)
        .def_rw("floor", &saltation::SystemParams::floor)
        .def_rw("top_wall", &saltation::SystemParams::top_wall)
        .def_rw("contact", &saltation::SystemParams::contact)
        .def_rw("gravity", &saltation::SystemParams::gravity)
        .def_rw("dt", &saltation::SystemParams::dt)
        .def_rw("skin", &saltation::SystemParams::skin)
        .def_rw("skin_min", &saltation::SystemParams::skin_min)
        .def_rw("viscous_damping", &saltation::SystemParams::viscous_damping)
        .def_rw("grains_per_thread", &saltation::SystemParams::grains_per_thread)
        .def_rw("wind", &saltation::SystemParams::wind)
        .def_rw("measure", &saltation::SystemParams::measure);

    nb::class_<System>(m, "System")
        .def(
            "__init__",
            [](System* s, const saltation::SystemParams& p, const In2& positions,
               const In1<double>& radius, const In1<double>& density,
               const In1<uint8_t>& frozen) {
                new (s) System(p, rows_vec(positions), vec(radius), vec(density), vec(frozen));
            },
            "params"_a, "positions"_a, "radius"_a, "density"_a, "frozen"_a,
            "Positions (N, 3) m, radii (N,) m, densities (N,) kg/m^3, frozen flags (N,) uint8.")
        .def("advance", &System::advance, "n_steps"_a, nb::call_guard<nb::gil_scoped_release>(),
             "Run n_steps velocity-Verlet steps entirely in C++.")
        .def(
            "add_grains",
            [](System& s, const In2& pos, const In2& vel, const In1<double>& radius,
               double density) { s.add_grains(rows_vec(pos), rows_vec(vel), vec(radius), density); },
            "positions"_a, "velocities"_a, "radius"_a, "density"_a)
        .def_prop_ro("n", [](const System& s) { return s.n; })
        .def_prop_ro("threads", &System::threads,
                     "The threads advance() runs on: at most n / params.grains_per_thread, at least 1.")
        .def_prop_ro("time", [](const System& s) { return s.time; })
        .def_prop_ro("steps", [](const System& s) { return s.steps; })
        .def_prop_ro("params", [](const System& s) { return s.params; })
        .def_prop_ro("neighbor_builds", [](const System& s) { return s.neighbors.builds; })
        .def_prop_ro("neighbor_local_updates", [](const System& s) { return s.neighbors.local_updates; })
        .def_prop_ro("memory_bytes", &System::memory_bytes)
        .def_prop_ro("overlapping_pairs", &System::overlapping_pairs,
                     "Overlapping grain pairs at the last force evaluation (the floor not counted).")
        .def_prop_ro("positions", [](const System& s) { return rows_from_soa(s, s.pos); })
        .def_prop_ro("velocities", [](const System& s) { return rows_from_soa(s, s.vel); })
        .def_prop_ro("angular_velocities",
                     [](const System& s) { return rows_from_soa(s, s.omega); })
        .def_prop_ro("forces", [](const System& s) { return rows_from_soa(s, s.force); })
        .def_prop_ro("radii", [](const System& s) { return per_grain(s, s.radius.data()); })
        .def_prop_ro("masses", [](const System& s) { return per_grain(s, s.mass.data()); })
        .def_prop_ro("frozen", [](const System& s) { return per_grain(s, s.frozen.data()); })
        .def_prop_ro("contacts",
                     [](const System& s) { return per_grain(s, s.contacts.data()); })
        .def("set_positions", [](System& s, const In2& a) {
            soa_from_rows(s, s.pos, a, "positions");
            s.neighbors.ref_pos.clear();
        })
        .def("set_velocities", [](System& s, const In2& a) { soa_from_rows(s, s.vel, a, "velocities"); })
        .def("set_angular_velocities",
             [](System& s, const In2& a) { soa_from_rows(s, s.omega, a, "angular_velocities"); })
        .def(
            "store_in_order",
            [](System& s, const In1<int32_t>& ids) { s.store_in_order(vec(ids)); }, "ids"_a,
            nb::call_guard<nb::gil_scoped_release>(),
            "Keep the grains in memory in the order ids (their indices, each once), for "
            "locality; the dynamics go on to rounding, and every getter still lists the "
            "grains in their own order.")
        .def("kinetic_energy", &System::kinetic_energy, "Translational + rotational (J).")
        .def("potential_energy", &System::potential_energy, "Contact springs (J).")
        .def("contact_time", &System::contact_time_lightest_pair,
             "Contact duration t_c of the lightest mobile pair (s), DESIGN §2.2.")
        .def("damping", [](const System& s, double meff) {
            auto d = s.damping_for(meff);
            return nb::make_tuple(d.cn, d.ct);
        }, "meff"_a, "Normal and tangential damping coefficients (kg/s) for a pair.")
        // --- wind ---
        .def_prop_rw("h0", [](const System& s) { return s.wind.h0; },
                     [](System& s, double h) { s.wind.h0 = h; if (!s.params.wind.feedback) s.wind.reset_profile(); })
        .def_prop_rw("ground_height", [](const System& s) { return s.wind.ground_height; },
                     [](System& s, double h) { s.wind.ground_height = h; })
        .def("update_bed_height", &System::update_bed_height)
        .def("wind_velocity", [](const System& s, const In1<double>& z) {
            std::vector<double> u(z.shape(0));
            for (size_t k = 0; k < u.size(); ++k) u[k] = s.wind.velocity(z.data()[k]);
            return new_array(u.data(), {u.size()});
        }, "z"_a, "Wind speed u(z) (m/s) of the current profile.")
        .def_prop_ro("wind_nodes_u", [](System& s) {
            s.wind.complete_profile();
            return new_array(s.wind.u_node.data(), {s.wind.u_node.size()}); })
        .def_prop_ro("wind_nodes_tau_p", [](const System& s) {
            return new_array(s.wind.tau_p_node.data(), {s.wind.tau_p_node.size()}); })
        .def("set_tau_p", [](System& s, const In1<double>& tau) {
            if (tau.shape(0) != s.wind.tau_p_node.size())
                throw std::invalid_argument("tau_p must have one value per wind grid node");
            s.wind.set_tau_p(tau.data());
        }, "tau_p"_a, "Prescribe tau_p at the grid nodes (Pa) and integrate Eqs 3-4.")
        .def_prop_ro("last_drag_x", [](const System& s) { return s.last_drag_x; })
        .def_prop_ro("last_ground_x", [](const System& s) { return s.last_ground_x; })
        // --- measurements ---
        .def("take_measurements", [](System& s) {
            const auto& a = s.acc;
            nb::dict d;
            d["samples"] = a.samples;
            d["flux"] = a.flux;
            d["flux2"] = a.flux2;
            d["airborne_mass"] = a.airborne_mass;
            d["airborne_count"] = a.airborne_count;
            d["drag_x"] = a.drag_x;
            d["ground_x"] = a.ground_x;
            d["fluid_stress_bed"] = a.fluid_stress_bed;
            d["tau_p_bed"] = a.tau_p_bed;
            d["profile_samples"] = a.profile_samples;
            const size_t b = a.mass.size();
            d["solid_volume"] = new_array(a.solid_volume.data(), {b});
            d["mass"] = new_array(a.mass.data(), {b});
            d["momentum_x"] = new_array(a.momentum_x.data(), {b});
            d["wind_u"] = new_array(a.wind_u.data(), {b});
            d["tau_p"] = new_array(a.tau_p.data(), {b});
            // The threads record hops as they end, in whatever order they
            // get there; sorted (by lift-off time, then the other numbers),
            // so that the result does not depend on the thread count or timing.
            std::vector<std::array<double, 7>> hops(a.hops.size() / 7);
            std::memcpy(hops.data(), a.hops.data(), hops.size() * sizeof(hops[0]));
            std::sort(hops.begin(), hops.end());
            d["hops"] = new_array(hops.empty() ? nullptr : hops[0].data(), {hops.size(), 7});
            s.acc.reset();
            return d;
        }, "Return the running sums since the last call (see measure.hpp) and reset them.")
        // --- exact state, for bit-for-bit save and load: arrays in slot order,
        // and grain_id, the original index of the grain in each slot; the
        // keys of get_state are the arguments of set_state (set_state(**st)) ---
        .def("get_state", [](const System& s) {
            nb::dict d;
            std::vector<int32_t> ids(s.n);
            for (int i = 0; i < s.n; ++i) ids[i] = id_of(s, i);
            d["grain_id"] = new_array(ids.data(), {(size_t)s.n});
            const size_t n3 = 3 * (size_t)s.n;
            d["pos"] = new_array(s.pos.data(), {n3});
            d["vel"] = new_array(s.vel.data(), {n3});
            d["omega"] = new_array(s.omega.data(), {n3});
            d["force"] = new_array(s.force.data(), {n3});
            d["torque"] = new_array(s.torque.data(), {n3});
            d["floor_history"] = new_array(s.floor_history.data(), {n3});
            d["image_x"] = new_array(s.image_x.data(), {(size_t)s.n});
            d["nl_start"] = new_array(s.neighbors.start.data(), {s.neighbors.start.size()});
            d["nl_index"] = new_array(s.neighbors.index.data(), {s.neighbors.index.size()});
            const std::vector<double> rows = s.neighbors.history_rows();
            d["nl_history"] = new_array(rows.data(), {rows.size()});
            d["nl_ref_pos"] = new_array(s.neighbors.ref_pos.data(), {s.neighbors.ref_pos.size()});
            d["nl_half_skin"] = new_array(s.neighbors.half_skin.data(), {s.neighbors.half_skin.size()});
            d["time_steps"] = s.steps;
            d["h0"] = s.wind.h0;
            d["ground_height"] = s.wind.ground_height;
            return d;
        })
        .def("set_state", [](System& s, const In1<double>& pos, const In1<double>& vel,
                             const In1<double>& omega, const In1<double>& force,
                             const In1<double>& torque, const In1<double>& floor_history,
                             const In1<int32_t>& image_x, const In1<int64_t>& nl_start,
                             const In1<int32_t>& nl_index, const In1<double>& nl_history,
                             const In1<double>& nl_ref_pos, const In1<double>& nl_half_skin, int64_t time_steps,
                             double h0, double ground_height,
                             std::optional<In1<int32_t>> grain_id) {
            if (grain_id) {  // first the grains into those slots, then their state
                if (grain_id->shape(0) != (size_t)s.n)
                    throw std::invalid_argument("state: grain_id must have N entries, one per grain");
                s.store_in_order(vec(*grain_id));
            }
            const size_t n3 = 3 * (size_t)s.n;
            assign(s.pos, pos, n3, "pos");
            assign(s.vel, vel, n3, "vel");
            assign(s.omega, omega, n3, "omega");
            assign(s.force, force, n3, "force");
            assign(s.torque, torque, n3, "torque");
            assign(s.floor_history, floor_history, n3, "floor_history");
            assign(s.image_x, image_x, (size_t)s.n, "image_x");
            assign(s.neighbors.start, nl_start, (size_t)s.n + 1, "nl_start");
            assign(s.neighbors.index, nl_index, (size_t)s.neighbors.start.back(), "nl_index");
            std::vector<double> rows;
            assign(rows, nl_history, 3 * s.neighbors.index.size(), "nl_history");
            s.neighbors.set_history_rows(rows.data());
            assign(s.neighbors.ref_pos, nl_ref_pos, n3, "nl_ref_pos");
            s.neighbors.bring_references_to_grains(s.n, s.pos.data(), s.params.lx, s.params.ly);
            s.neighbors.moved_bound = INFINITY;  // unknown: measure displacements
            std::vector<double> h;
            assign(h, nl_half_skin, (size_t)s.n, "nl_half_skin");
            s.neighbors.set_half_skin(s.n, h.data(), s.frozen.data());
            s.steps = time_steps;
            s.time = time_steps * s.params.dt;
            s.wind.h0 = h0;
            s.wind.ground_height = ground_height;
            s.wind.reset_profile();
            s.neighbors.index_pairs(s.n, s.frozen.data());
            s.fill_pair_coefficients();
        }, "pos"_a, "vel"_a, "omega"_a, "force"_a, "torque"_a, "floor_history"_a, "image_x"_a,
           "nl_start"_a, "nl_index"_a, "nl_history"_a, "nl_ref_pos"_a, "nl_half_skin"_a, "time_steps"_a,
           "h0"_a, "ground_height"_a, "grain_id"_a = nb::none());
}
