// SPDX-License-Identifier: MIT
// The runtime bindings: Simulation and what its calls return. Why a scene file goes through
// the tools' common code: it means what it means to stab-run, so the module reads it with
// stab-run's parser instead of keeping a second copy.

#include "simulation.hpp"

#include <atomic>
#include <memory>
#include <optional>

#include "model.hpp"
#include "scene.hpp"
#include "stab/runtime/simulation.hpp"

namespace stab::python {
namespace {

struct Simulation;

/// The owner of positions/velocities views: while one lives, the simulation knows that numpy
/// arrays point into its state (a cut, which reallocates the state, is then refused).
struct StateViewOwner {
    py::object simulation;
    Simulation* sim;
    StateViewOwner(py::object o, Simulation* s);
    ~StateViewOwner();
    StateViewOwner(const StateViewOwner&) = delete;
    StateViewOwner& operator=(const StateViewOwner&) = delete;
};

struct Simulation {
    std::optional<runtime::Simulation> sim;
    std::atomic<bool> busy{false};
    int live_views = 0;  // guarded by the GIL
    bool scheduled_cuts = false;

    /// Held by every call that touches the simulation: a second thread gets a clear error
    /// instead of a data race while advance() runs without the GIL.
    struct Guard {
        Simulation& s;
        explicit Guard(Simulation& sim) : s(sim) {
            bool expected = false;
            if (!s.busy.compare_exchange_strong(expected, true))
                throw Exception(
                    "this Simulation is busy in advance() or step() on another thread; "
                    "a simulation is stepped by one thread at a time");
        }
        ~Guard() { s.busy.store(false); }
    };

    runtime::Simulation& get() { return *sim; }

    void refuse_cut_with_views(const char* what) const {
        if (live_views > 0)
            throw Exception(std::string(what) + ": a cut reallocates the state, and " +
                            std::to_string(live_views) +
                            " positions/velocities view(s) of this simulation are still alive; delete them "
                            "(or keep copies, np.array(sim.positions)) first");
    }
};

StateViewOwner::StateViewOwner(py::object o, Simulation* s) : simulation(std::move(o)), sim(s) {
    ++sim->live_views;
}
StateViewOwner::~StateViewOwner() { --sim->live_views; }

py::array state_view(const py::object& self, bool velocities) {
    auto& s = self.cast<Simulation&>();
    Simulation::Guard guard(s);
    const auto span = velocities ? s.get().velocities() : s.get().positions();
    auto owner = py::cast(new StateViewOwner(self, &s), py::return_value_policy::take_ownership);
    return view(span.data(), {static_cast<py::ssize_t>(span.size() / 3), py::ssize_t{3}}, owner);
}

const char* const scene_options[] = {"integrator",
                                     "dt",
                                     "force_dt",
                                     "damping",
                                     "gravity",
                                     "weigh_added_mass",
                                     "initial_velocity",
                                     "initial_angular_velocity",
                                     "corotational",
                                     "rotation_iterations",
                                     "filtered_treatment",
                                     "threads",
                                     "fixed_box",
                                     "fixed_plane",
                                     "fixed_nodes",
                                     "fixed_velocity",
                                     "loads",
                                     "projection_tolerance",
                                     "projection_max_iterations",
                                     "implicit_scheme",
                                     "implicit_retention",
                                     "implicit_solver",
                                     "implicit_cg_tolerance",
                                     "implicit_cg_max_iterations",
                                     "cut_snap",
                                     "cut_filter",
                                     "energy_factor",
                                     "check_interval"};

/// A keyword that is not a scene setting is refused, with the list of those that are.
void check_scene_keys(const py::kwargs& kw) {
    for (const auto& item : kw) {
        const auto key = py::str(item.first).cast<std::string>();
        if (std::none_of(std::begin(scene_options), std::end(scene_options),
                         [&](const char* k) { return key == k; })) {
            std::string known;
            for (const char* k : scene_options)
                known += (known.empty() ? "" : ", ") + std::string(k);
            throw Exception("Simulation: unknown scene setting '" + key + "' (settings: " + known + ")");
        }
    }
}

bool has_setting(const py::kwargs& kw, const char* k) { return kw.contains(k) && !kw[k].is_none(); }

/// The settings that are one value each.
void apply_value_settings(const py::kwargs& kw, runtime::Scene& r) {
    auto given = [&](const char* k) { return has_setting(kw, k); };
    auto get = [&](const char* k) { return kw[k]; };
    if (given("integrator"))
        r.integrator = parse_enum("Simulation: integrator",
                                  setting<std::string>(kw, "Simulation", "integrator"), integrator_text, 3);
    if (given("dt"))
        r.dt = setting<double>(kw, "Simulation", "dt");
    if (given("force_dt"))
        r.force_dt = setting<bool>(kw, "Simulation", "force_dt");
    if (given("damping"))
        r.damping = setting<double>(kw, "Simulation", "damping");
    if (given("gravity"))
        r.gravity = vec3(get("gravity"), "gravity");
    if (given("weigh_added_mass"))
        r.weigh_added_mass = setting<bool>(kw, "Simulation", "weigh_added_mass");
    if (given("initial_velocity"))
        r.initial_velocity = vec3(get("initial_velocity"), "initial_velocity");
    if (given("initial_angular_velocity"))
        r.initial_angular_velocity = vec3(get("initial_angular_velocity"), "initial_angular_velocity");
    if (given("corotational"))
        r.corotational = setting<bool>(kw, "Simulation", "corotational");
    if (given("rotation_iterations"))
        r.rotation_iterations = setting<int>(kw, "Simulation", "rotation_iterations");
    if (given("filtered_treatment"))
        r.filtered_treatment = parse_enum("Simulation: filtered_treatment",
                                          setting<std::string>(kw, "Simulation", "filtered_treatment"),
                                          filtered_treatment_text, 4);
    if (given("threads"))
        r.threads = setting<int>(kw, "Simulation", "threads");
    if (given("projection_tolerance"))
        r.projection.tolerance = setting<double>(kw, "Simulation", "projection_tolerance");
    if (given("projection_max_iterations"))
        r.projection.max_iterations = setting<int>(kw, "Simulation", "projection_max_iterations");
    if (given("implicit_scheme"))
        r.implicit.scheme =
            parse_enum("Simulation: implicit_scheme",
                       setting<std::string>(kw, "Simulation", "implicit_scheme"), implicit_scheme_text, 5);
    if (given("implicit_retention"))
        r.implicit.retention = setting<double>(kw, "Simulation", "implicit_retention");
    if (given("implicit_solver"))
        r.implicit.solver =
            parse_enum("Simulation: implicit_solver",
                       setting<std::string>(kw, "Simulation", "implicit_solver"), implicit_solver_text, 3);
    if (given("implicit_cg_tolerance"))
        r.implicit.cg_tolerance = setting<double>(kw, "Simulation", "implicit_cg_tolerance");
    if (given("implicit_cg_max_iterations"))
        r.implicit.cg_max_iterations = setting<int>(kw, "Simulation", "implicit_cg_max_iterations");
    if (given("cut_snap"))
        r.cut.snap = setting<double>(kw, "Simulation", "cut_snap");
    if (given("cut_filter"))
        r.cut.filter = setting<bool>(kw, "Simulation", "cut_filter");
    if (given("energy_factor"))
        r.health.energy_factor = setting<double>(kw, "Simulation", "energy_factor");
    if (given("check_interval"))
        r.health.check_interval = setting<int>(kw, "Simulation", "check_interval");
}

/// `loads`: a sequence of (node, (fx, fy, fz)), replacing the scene's loads.
void apply_loads(const py::kwargs& kw, runtime::Scene& r) {
    auto given = [&](const char* k) { return has_setting(kw, k); };
    auto get = [&](const char* k) { return kw[k]; };
    if (given("loads")) {
        r.loads.clear();
        for (const auto& l : get("loads")) {
            const auto pair = py::reinterpret_borrow<py::sequence>(l);
            if (pair.size() != 2)
                throw Exception("loads: each load is (node, (fx, fy, fz))");
            std::int32_t node = 0;
            try {
                node = pair[0].cast<std::int32_t>();
            } catch (const py::cast_error&) {
                throw Exception("loads: node " + py::repr(pair[0]).cast<std::string>() +
                                " is not a node index");
            }
            r.loads.push_back({node, vec3(pair[1], "loads: force")});
        }
    }
}

/// The fixed sets, as stab-run takes them: the model's baked mask always, then the box, plane
/// and node list given here, all moving with `fixed_velocity`.
void apply_fixed(const py::kwargs& kw, runtime::Scene& r) {
    auto given = [&](const char* k) { return has_setting(kw, k); };
    auto get = [&](const char* k) { return kw[k]; };
    if (given("fixed_box") || given("fixed_plane") || given("fixed_nodes")) {
        // as stab-run: the model's baked mask always, then the sets given here
        runtime::Path path;
        if (given("fixed_velocity"))
            path.velocity = vec3(get("fixed_velocity"), "fixed_velocity");
        r.fixed.clear();
        runtime::FixedSet mask;
        mask.selection = runtime::Selection::model_mask;
        mask.path = path;
        r.fixed.push_back(mask);
        // a box (its two corners) or a plane (a point and the normal): six values, two points
        auto add_six = [&](const char* key, runtime::Selection selection) {
            if (!given(key))
                return;
            const auto v = fixed_values<6>(get(key), key);
            runtime::FixedSet f;
            f.selection = selection;
            f.a = {v[0], v[1], v[2]};
            f.b = {v[3], v[4], v[5]};
            f.path = path;
            r.fixed.push_back(f);
        };
        add_six("fixed_box", runtime::Selection::box);
        add_six("fixed_plane", runtime::Selection::half_space);
        if (given("fixed_nodes")) {
            runtime::FixedSet f;
            f.selection = runtime::Selection::nodes;
            f.nodes = setting<std::vector<std::int32_t>>(kw, "Simulation", "fixed_nodes");
            f.path = path;
            r.fixed.push_back(f);
        }
    } else if (given("fixed_velocity")) {
        throw Exception("fixed_velocity: give the fixed nodes too (fixed_box, fixed_plane or fixed_nodes)");
    }
}

/// The runtime's Scene defaults (or a scene file's settings) with the keyword arguments on top.
runtime::Scene make_scene(const py::object& scene_file, const py::kwargs& kw) {
    check_scene_keys(kw);
    runtime::Scene r;
    if (!scene_file.is_none()) {
        const auto file = path_text(scene_file);
        const char* argv[] = {"stab", "--scene", file.c_str()};
        std::string positional;
        const auto parsed = tools::parse_command_line(tools::Tool::run, 3, argv, positional);
        if (!parsed)
            throw Exception(file + ": not a scene");
        r = parsed->runtime;
    }
    try {
        apply_value_settings(kw, r);
        apply_loads(kw, r);
        apply_fixed(kw, r);
    } catch (const py::cast_error& e) {
        throw Exception(std::string("Simulation: a scene setting has the wrong type: ") + e.what());
    }
    return r;
}

std::string runtime_message(const runtime::Error& e) {
    return std::string(runtime::error_code_name(e.code)) + ": " + e.message;
}

void init_simulation(Simulation& self, const py::object& model_or_path, const py::object& scene_file,
                     const py::kwargs& kw) {
    const auto scene = make_scene(scene_file, kw);
    std::optional<runtime::Result<runtime::Simulation>> r;
    if (py::isinstance<Model>(model_or_path)) {
        auto copy = model_or_path.cast<const Model&>().model;
        py::gil_scoped_release release;
        r.emplace(runtime::Simulation::create(std::move(copy), scene));
    } else {
        const auto file = path_text(model_or_path);
        py::gil_scoped_release release;
        r.emplace(runtime::Simulation::load(file, scene));
    }
    flush_warnings();
    if (!r->ok())
        throw Exception(runtime_message(r->error()));
    self.sim.emplace(std::move(*r).value());
    self.scheduled_cuts = !scene.cuts.empty() || !scene.blade.empty();
}

runtime::StepStatus advance(Simulation& self, std::int64_t count) {
    if (count < 0)
        throw Exception("advance: count = " + std::to_string(count) + ", expected >= 0");
    Simulation::Guard guard(self);
    if (self.scheduled_cuts)
        self.refuse_cut_with_views("advance (the scene schedules cuts)");
    // In chunks, so that Ctrl-C reaches a long run; the chunks return what one call would.
    constexpr std::int64_t chunk = 1000;
    auto result = runtime::StepStatus::ok;
    for (std::int64_t done = 0; done < count;) {
        const auto n = std::min(chunk, count - done);
        runtime::StepStatus st;
        {
            py::gil_scoped_release release;
            st = self.get().advance(n);
        }
        done += n;
        flush_warnings();
        if (runtime::is_failure(st))
            return st;
        if (st == runtime::StepStatus::projection_not_converged)
            result = st;
        if (done < count && PyErr_CheckSignals() != 0)
            throw py::error_already_set();
    }
    return result;
}

std::vector<double> state_input(Simulation& self, const py::handle& obj, const char* name) {
    return vec3_rows(obj, name, static_cast<py::ssize_t>(self.get().node_count()));
}

py::object cut(Simulation& self, const py::object& normal, double offset, const py::object& box,
               const py::object& triangle) {
    Simulation::Guard guard(self);
    self.refuse_cut_with_views("cut");
    if (normal.is_none() == triangle.is_none())
        throw Exception("cut: give either normal (and offset, box) or triangle");
    std::optional<runtime::Result<runtime::CutReport>> r;
    if (!normal.is_none()) {
        runtime::CutPlane plane;
        plane.normal = vec3(normal, "cut: normal");
        if (!std::isfinite(offset))
            throw Exception("cut: offset is not finite");
        plane.offset = offset;
        if (!box.is_none()) {
            const auto b = fixed_values<6>(box, "cut: box");
            plane.bounded = true;
            plane.box_min = {b[0], b[1], b[2]};
            plane.box_max = {b[3], b[4], b[5]};
        }
        py::gil_scoped_release release;
        r.emplace(self.get().cut(plane));
    } else {
        const auto rows = fixed_values<9>(as_array(triangle).attr("reshape")(-1), "cut: triangle");
        runtime::CutTriangle t;
        t.a = {rows[0], rows[1], rows[2]};
        t.b = {rows[3], rows[4], rows[5]};
        t.c = {rows[6], rows[7], rows[8]};
        py::gil_scoped_release release;
        r.emplace(self.get().cut(t));
    }
    flush_warnings();
    if (!r->ok())
        throw Exception(runtime_message(r->error()));
    return py::cast(r->value());
}

py::dict phases_dict(const runtime::Phases& p) {
    py::dict d;
    d["rotation"] = p.rotation;
    d["matrix_free_forces"] = p.matrix_free_forces;
    d["filtered_forces"] = p.filtered_forces;
    d["external_forces"] = p.external_forces;
    d["damping"] = p.damping;
    d["prescribed_motion"] = p.prescribed_motion;
    d["projection"] = p.projection;
    d["implicit"] = p.implicit;
    d["cholmod"] = p.cholmod;
    d["threads"] = p.threads;
    return d;
}

void define_stats(py::module_& m) {
    py::class_<runtime::PhaseTimes>(m, "PhaseTimes", "Wall time of the phases, s")
        .def_readonly("forces", &runtime::PhaseTimes::forces)
        .def_readonly("integrate", &runtime::PhaseTimes::integrate)
        .def_readonly("treatment", &runtime::PhaseTimes::treatment)
        .def_readonly("health", &runtime::PhaseTimes::health)
        .def_readonly("total", &runtime::PhaseTimes::total);
    py::class_<runtime::StepStats>(m, "StepStats", "Statistics of one step")
        .def_readonly("status", &runtime::StepStats::status)
        .def_readonly("projection_iterations", &runtime::StepStats::projection_iterations)
        .def_readonly("projection_factorizations", &runtime::StepStats::projection_factorizations)
        .def_readonly("projection_converged", &runtime::StepStats::projection_converged)
        .def_readonly("max_violation", &runtime::StepStats::max_violation)
        .def_readonly("kinetic_energy", &runtime::StepStats::kinetic_energy)
        .def_readonly("added_kinetic_energy", &runtime::StepStats::added_kinetic_energy)
        .def_readonly("elastic_energy", &runtime::StepStats::elastic_energy)
        .def_readonly("energy_bound", &runtime::StepStats::energy_bound)
        .def_readonly("times", &runtime::StepStats::times);
    py::class_<runtime::RunStats>(m, "RunStats", "Totals over all steps")
        .def_readonly("steps", &runtime::RunStats::steps)
        .def_readonly("projection_iterations", &runtime::RunStats::projection_iterations)
        .def_readonly("projection_factorizations", &runtime::RunStats::projection_factorizations)
        .def_readonly("projection_not_converged", &runtime::RunStats::projection_not_converged)
        .def_readonly("max_violation", &runtime::RunStats::max_violation)
        .def_readonly("times", &runtime::RunStats::times);
    py::class_<runtime::Simulation::Energy>(m, "Energy", "Mechanical energy, J")
        .def_readonly("kinetic", &runtime::Simulation::Energy::kinetic)
        .def_readonly("added_kinetic", &runtime::Simulation::Energy::added_kinetic)
        .def_readonly("elastic", &runtime::Simulation::Energy::elastic)
        .def_readonly("potential", &runtime::Simulation::Energy::potential)
        .def_property_readonly("total", [](const runtime::Simulation::Energy& e) {
            return e.kinetic + e.added_kinetic + e.elastic + e.potential;
        });
    py::class_<runtime::CutReport>(m, "CutReport", "What one cut did (docs/cutting.md)")
        .def_readonly("crossed_elements", &runtime::CutReport::crossed_elements)
        .def_readonly("new_elements", &runtime::CutReport::new_elements)
        .def_readonly("edge_nodes", &runtime::CutReport::edge_nodes)
        .def_readonly("duplicated_nodes", &runtime::CutReport::duplicated_nodes)
        .def_readonly("separated_faces", &runtime::CutReport::separated_faces)
        .def_readonly("rebaked_elements", &runtime::CutReport::rebaked_elements)
        .def_readonly("newly_filtered", &runtime::CutReport::newly_filtered)
        .def_readonly("filtered_elements", &runtime::CutReport::filtered_elements)
        .def_readonly("constraints", &runtime::CutReport::constraints)
        .def_readonly("treatment_rebuilt", &runtime::CutReport::treatment_rebuilt)
        .def_readonly("omega2_max_unfiltered", &runtime::CutReport::omega2_max_unfiltered);
}

using SimulationClass = py::class_<Simulation>;

// Stepping, the state and cuts.
void define_simulation_stepping(SimulationClass& c) {
    c.def(
         "step",
         [](Simulation& s) {
             Simulation::Guard guard(s);
             if (s.scheduled_cuts)
                 s.refuse_cut_with_views("step (the scene schedules cuts)");
             runtime::StepStatus st;
             {
                 py::gil_scoped_release release;
                 st = s.get().step();
             }
             flush_warnings();
             return st;
         },
         "One step; returns its StepStatus")
        .def("advance", &advance, py::arg("count"),
             "count steps without the GIL; stops at the first failure and returns its status")
        .def_property_readonly(
            "positions", [](py::object self) { return state_view(self, false); },
            "(n, 3) float64 read-only view of the positions, m (no copy)")
        .def_property_readonly(
            "velocities", [](py::object self) { return state_view(self, true); },
            "(n, 3) float64 read-only view of the velocities, m/s (no copy)")
        .def(
            "set_positions",
            [](Simulation& s, const py::object& x) {
                Simulation::Guard guard(s);
                const auto v = state_input(s, x, "positions");
                if (!s.get().set_positions(v))
                    throw Exception("set_positions: refused by the runtime");
            },
            py::arg("x"))
        .def(
            "set_velocities",
            [](Simulation& s, const py::object& x) {
                Simulation::Guard guard(s);
                const auto v = state_input(s, x, "velocities");
                if (!s.get().set_velocities(v))
                    throw Exception("set_velocities: refused by the runtime");
            },
            py::arg("v"))
        .def("cut", &cut, py::arg("normal") = py::none(), py::arg("offset") = 0.0,
             py::arg("box") = py::none(), py::arg("triangle") = py::none(),
             "cut(normal, offset=0, box=None) along the plane normal·X = offset, or cut(triangle=(a, b, c)); "
             "rest coordinates; returns a CutReport");
}

// What can be read off or changed between steps: energy, forces, the step.
void define_simulation_observers(SimulationClass& c) {
    c.def("energy",
          [](Simulation& s) {
              Simulation::Guard guard(s);
              return s.get().energy();
          })
        .def(
            "internal_forces",
            [](Simulation& s) {
                Simulation::Guard guard(s);
                py::array_t<double> out({static_cast<py::ssize_t>(s.get().node_count()), py::ssize_t{3}});
                s.get().internal_forces({out.mutable_data(), static_cast<std::size_t>(out.size())});
                return out;
            },
            "(n, 3) internal elastic forces at the current positions, N (a new array)")
        .def(
            "set_dt",
            [](Simulation& s, double dt) {
                Simulation::Guard guard(s);
                const auto r = s.get().set_dt(dt);
                flush_warnings();
                if (!r.ok())
                    throw Exception(runtime_message(r.error()));
                return r.value();
            },
            py::arg("dt"));
}

// Read-only properties: statistics, time, counts, the fixed mask and the cut reports.
void define_simulation_properties(SimulationClass& c) {
    c.def_property_readonly("last_step",
                            [](Simulation& s) {
                                Simulation::Guard g(s);
                                return s.get().last_step();
                            })
        .def_property_readonly("totals",
                               [](Simulation& s) {
                                   Simulation::Guard g(s);
                                   return s.get().totals();
                               })
        .def_property_readonly("phases", [](Simulation& s) { return phases_dict(s.get().phases()); })
        .def_property_readonly(
            "dt", [](Simulation& s) { return s.get().dt(); }, "s")
        .def_property_readonly(
            "time",
            [](Simulation& s) {
                Simulation::Guard g(s);
                return s.get().time();
            },
            "s")
        .def_property_readonly("stability_radius", [](Simulation& s) { return s.get().stability_radius(); })
        .def_property_readonly("node_count",
                               [](Simulation& s) {
                                   Simulation::Guard g(s);
                                   return s.get().node_count();
                               })
        .def_property_readonly("tet_count",
                               [](Simulation& s) {
                                   Simulation::Guard g(s);
                                   return s.get().tet_count();
                               })
        .def_property_readonly("constraint_count",
                               [](Simulation& s) {
                                   Simulation::Guard g(s);
                                   return s.get().constraint_count();
                               })
        .def_property_readonly(
            "fixed_mask",
            [](Simulation& s) {
                Simulation::Guard g(s);
                const auto f = s.get().fixed_mask();
                py::array_t<bool> out(static_cast<py::ssize_t>(f.size()));
                for (std::size_t i = 0; i < f.size(); ++i)
                    out.mutable_data()[i] = f[i] != 0;
                return out;
            },
            "(n,) bool, a new array")
        .def_property_readonly("cut_reports", [](Simulation& s) {
            Simulation::Guard g(s);
            const auto r = s.get().cut_reports();
            return std::vector<runtime::CutReport>(r.begin(), r.end());
        });
}

void define_simulation_class(py::module_& m) {
    py::class_<StateViewOwner>(m, "_StateViewOwner");

    SimulationClass c(m, "Simulation", "A model stepped in a scene (docs/python.md, docs/runtime.md)");
    c.def(py::init([](const py::object& model, const py::object& scene, const py::kwargs& kw) {
              auto s = std::make_unique<Simulation>();
              init_simulation(*s, model, scene, kw);
              return s;
          }),
          py::arg("model"), py::arg("scene") = py::none(),
          "Simulation(model, scene=None, **settings): model is a stab.Model or a .stab path; scene a scene "
          "file (read as stab-run reads it) or None (the runtime's defaults); keyword settings go on top.");
    define_simulation_stepping(c);
    define_simulation_observers(c);
    define_simulation_properties(c);
}

}  // namespace

void define_runtime(py::module_& m) {
    define_stats(m);
    define_simulation_class(m);
}

}  // namespace stab::python
