// The granular system: particle arrays (structure of arrays), walls, contact
// parameters and the time-step loop. DESIGN §2.1-2.3, §3.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "aligned.hpp"
#include "contact.hpp"
#include "grain_pass.hpp"  // KickDriftArgs
#include "neighbors.hpp"
#include "pair_kernel.hpp"
#include "measure.hpp"
#include "wind.hpp"

namespace saltation {

struct ContactParams {
    double kn = 157.0;  // N/m (Table S1)
    double kt = 52.0;   // N/m (Table S1)
    double mu = 0.3;    // Coulomb coefficient (Table S1)
    // Damping mode: restitution (per-pair gamma from m_eff, DESIGN §2.2) or
    // LAMMPS convention (gamma_n, gamma_t in 1/s, force = -gamma m_eff v).
    bool use_restitution = true;
    double restitution = 0.9;
    double gamma_n = 0.0;  // 1/s, LAMMPS mode only
    double gamma_t = 0.0;  // 1/s, LAMMPS mode only
};

struct SystemParams {
    double lx = 0.04, ly = 0.0016, lz = 0.2;  // m
    bool floor = true;                       // frictional floor at z = 0
    bool top_wall = true;                    // specular wall at z = lz
    ContactParams contact;
    double gravity = 9.81;           // m/s^2, along -z
    double dt = 5e-7;                // s
    // Verlet skin (m), per grain (neighbors.hpp): each list build gives grain
    // i the skin 2 x kStepsPerBuild x |v_i| dt, clamped to [skin_min, skin]
    // (fast grains get room, grains at rest a short list); skin_min = skin
    // fixes it.
    double skin = 4e-5;
    double skin_min = 4e-6;
    double viscous_damping = 0.0;    // 1/s, global -c m v (bed preparation only)
    // advance() runs on at most n / grains_per_thread threads (at least 1;
    // 0: every thread OpenMP gives it); results do not depend on it. On 2
    // cores here (benchmarks/thread_crossover.py, docs/benchmarks/README.md
    // item 19) a step of 264 grains takes 8.9-9.4 us on 1 thread and
    // 12.9-15.3 on 2; 529 and 846 grains gain 0.61-1.17x from the second
    // thread, 1 692 grains 1.22-1.32x.
    int grains_per_thread = 512;
    WindParams wind;
    MeasureParams measure;
};

class System {
public:
    System(const SystemParams& p, const std::vector<double>& pos /*N x 3 row-major*/,
           const std::vector<double>& radius, const std::vector<double>& density,
           const std::vector<uint8_t>& frozen);

    void advance(int64_t n_steps);
    // The threads advance() runs on (SystemParams::grains_per_thread).
    int threads() const;
    void add_grains(const std::vector<double>& pos, const std::vector<double>& vel,
                    const std::vector<double>& radius, double density);

    // Store the grains in the order ids, their original indices (the order
    // they were given in), each once: slot s then holds grain ids[s]. Every
    // per-grain array and the neighbour list follow them
    // (NeighborList::renumber), so the dynamics go on as before, to rounding
    // (sums over pairs come in another order). For locality: the threads and
    // kernel partitions take ranges of slots (bed.storage_order in Python).
    void store_in_order(const std::vector<int32_t>& ids);
    // The original index of the grain in each slot (empty: the identity).
    AlignedVector<int32_t> grain_id;

    // Energies (J) of mobile grains.
    double kinetic_energy() const;      // translational + rotational
    double potential_energy() const;    // contact springs (normal + tangential), not gravity

    // Contact time of the lightest mobile pair t_c (s) with its damping (DESIGN §2.2).
    double contact_time_lightest_pair() const;
    // Damping coefficients of a pair with effective mass meff (kg).
    Damping damping_for(double meff) const;

    int n = 0;
    SystemParams params;
    // SoA state: each of pos, vel, omega, force, torque holds x, y, z blocks of n.
    // force and torque are those of the last force pass whenever advance()
    // returns or measures (inside a run of steps they may be older: the force
    // pass kicks with them, GrainPassArgs::kick_next).
    AlignedVector<double> pos, vel, omega, force, torque;
    AlignedVector<double> radius, mass, inv_mass, inv_inertia;
    AlignedVector<uint8_t> frozen;
    AlignedVector<int32_t> contacts;      // contacts of each grain at the last force evaluation
    AlignedVector<double> floor_history;  // tangential history with the floor (3 per grain)
    NeighborList neighbors;
    Wind wind;
    Accumulators acc;
    // Hop tracking (SI §S4): free-flight flag, lift-off state, periodic image count in x.
    AlignedVector<uint8_t> airborne;
    std::vector<double> liftoff;  // 6 per grain: time, v_x, v_z, unwrapped x, last free v_x, v_z
    AlignedVector<int32_t> image_x;
    // Last force evaluation: total drag x and ground x-force on mobile grains (N).
    double last_drag_x = 0.0, last_ground_x = 0.0;

    // Per-pair damping data of the current neighbour list (after a build or a state load).
    void fill_pair_coefficients();
    double pair_coefficient(int i, int j) const;  // of pair_coef, entry i -> j
    // Bed height h0 (DESIGN §2.4): evaluated now, stored in wind.h0.
    void update_bed_height();
    double time = 0.0;
    int64_t steps = 0;

    size_t memory_bytes() const;
    // Overlapping grain pairs at the last force evaluation (the floor not counted).
    int64_t overlapping_pairs() const { return last_overlaps_; }

private:
    void validate() const;
    // Forces and torques at the current positions; update_history advances
    // the tangential histories by dt; finish_step then ends the time step
    // (clock, second half kick, hop tracking); kick_next then also does the
    // next step's first half kick.
    void compute_forces(bool update_history, bool finish_step, bool kick_next);
    // First half kick and drift (unless the last force pass did them, with
    // kick_next); returns the largest excess (m^2, > 0: rebuild the list).
    double kick_and_drift();
    // Whether the drift measures each grain's displacement (else the largest speed),
    // the drift's arguments, and its result turned into the largest excess.
    bool drift_is_exact() const;
    double unmeasured_motion_limit() const;  // m: the bound on the motion below which it is not measured
    KickDriftArgs drift_args(bool exact);
    double excess_after_drift(bool exact, double m);
    double next_excess_ = 0.0;  // that of the drift done by the last force pass (kick_next)
    template <bool kWind, bool kDamped>
    void sum_forces(int lo, int hi, bool update_history, double kick_h, bool kick_next, DragBins* bins,
                    const BlockSums& sums);
    ContactForce floor_contact(int i, double overlap, bool update_history);
    // track_hop and floor_contact as callbacks of the vectorised per-grain
    // passes (grain_pass.hpp).
    static void track_hop_of(void* system, int i);
    static ContactForce floor_contact_of(void* system, int i, double overlap, bool update_history);
    // Wind::velocity_in, the same way (DragArgs).
    static double wind_velocity_of(const void* system, double z, int cell);
    void kick_range(double half_dt, int lo, int hi);
    double drift_range(int lo, int hi, bool exact);
    template <bool kExact>
    double drift_range_of(int lo, int hi);
    // Excess (m^2) of grain i: its squared displacement from its reference
    // less its squared half skin; the largest over mobile grains.
    double excess(int i) const;
    // The same of a displacement d = x - x_ref (m) and half skin h (m):
    // |d|^2 - h^2. No minimum image: the references follow the wraps
    // (NeighborList::ref_pos), as in the vector passes' skin test.
    static double excess_of(double dx, double dy, double dz, double h) {
        return dx * dx + dy * dy + dz * dz - h * h;
    }
    double largest_excess() const;
    void ensure_neighbors();
    // If excess > 0 (a grain left its skin): update_list_locally, or if it
    // declines (or the list cannot be updated: no grid), a full build.
    void rebuild_if_moved(double excess);
    // The list updated around the grains past kLocalUpdateReach of their
    // half skin (NeighborList::update_around), if they are at most
    // kLocalUpdateGrains; returns whether it was. An update copies the
    // whole list and searches around each grain: on the 26 444-grain
    // kamath2022 bed it took 0.64 ms for 4 grains and 8.5 ms on average
    // when up to 806 (n / 32) were allowed, against 6.6 ms for a build
    // (docs/benchmarks/README.md, item 33).
    bool update_list_locally();
    static constexpr double kLocalUpdateReach = 0.8;
    static constexpr int kLocalUpdateGrains = 32;
    double half_skin_of(int i) const;  // m, for a list build now
    void sample_scalars();
    void sample_profiles();
    void track_hop(int i);
    void resize_per_grain();
    AlignedVector<double> drag_a_, drag_k_;  // per-grain drag coefficients (Eq. 1)
    // Per grain, for the scalar pass with the wind only (the vector pass keeps
    // them in registers): v_x - u(z) and the drag factor of the last force pass.
    AlignedVector<double> drag_rx_, drag_fac_;
    AlignedVector<int32_t> drag_cell_;  // wind cell of each grain (-1 below h0), feedback steps
    // The drag binned on feedback steps (DragBins): thread t's from its first grain on.
    AlignedVector<int32_t> binned_cell_;
    AlignedVector<double> binned_dx_;
    // The drag and ground-force sums of each block of kSumBlock grains of a
    // force pass (BlockSums: all drag sums, then all ground sums).
    AlignedVector<double> block_sums_;
    // Add them to the wind's histogram in grain order (threads in grain
    // order), so that it does not depend on the thread count.
    void bin_drag(const std::vector<DragBins>& bins, int top);
    int prepare_drag(int lo, int hi, bool cells);  // the highest cell of a grain (-1: none)
    // Pair kernel sums (pair_kernel.hpp): kRowWidth doubles for each grain
    // [lo, hi) of each of the list's partitions, 64-byte aligned, partition p
    // from row row_offset_[p] on. All zero between force passes: the
    // per-grain totals zero each row they read.
    std::vector<double> row_storage_;
    int64_t row_offset_[NeighborList::kPartitions] = {};
    double* partition_rows(int p);  // the row of grain lo of partition p
    // Force passes so far, and the pass whose pair kernel each partition has
    // finished (read and written atomically: the threads' phase 2 waits on it).
    int64_t force_pass_ = 0;
    int64_t partition_done_[NeighborList::kPartitions] = {};
    // Overlapping entries of the current pass (two-pass kernel), and how many
    // pairs overlapped in the last pass (-1 before the first).
    AlignedVector<int32_t> overlap_list_;
    int64_t last_overlaps_ = -1;
    DampingLaw damping_law_{};  // of params.contact (resize_per_grain)
};

}  // namespace saltation
