// SPDX-License-Identifier: MIT
// stab_embed: load a baked model (.stab), hang it under gravity, step it and print a few numbers.
// The smallest complete use of the runtime's API. It hangs from the nodes the bake fixed (a
// certified model's step relies on them: the runtime refuses a scene that frees one), or, when
// the model fixes none, from its lowest nodes.
//
//   stab_embed model.stab [steps]

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "stab/core/log.hpp"
#include "stab/runtime/simulation.hpp"

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s model.stab [steps]\n", argv[0]);
        return 2;
    }
    const long steps = argc > 2 ? std::strtol(argv[2], nullptr, 10) : 1000;
    stab::set_log_sink(
        [](stab::LogLevel, std::string_view m) { std::fprintf(stderr, "%.*s\n", int(m.size()), m.data()); });

    // The scene: gravity along −z; the model's fixed nodes (an empty Scene::fixed keeps them), or
    // those near the bottom (a box below z_min + 1%) when it has none.
    stab::runtime::Scene scene;
    scene.gravity = {0, 0, -9.81};
    scene.damping = 1.0;
    auto loaded = stab::runtime::Simulation::load(argv[1], {});
    if (!loaded.ok()) {
        std::fprintf(stderr, "%s: %s\n",
                     std::string(stab::runtime::error_code_name(loaded.error().code)).c_str(),
                     loaded.error().message.c_str());
        return 1;
    }
    const auto& rest = loaded.value().model().rest_positions;
    const auto& baked_fixed = loaded.value().model().fixed;
    if (std::none_of(baked_fixed.begin(), baked_fixed.end(), [](auto f) { return f != 0; })) {
        double zmin = rest[2], zmax = rest[2];
        for (std::size_t i = 2; i < rest.size(); i += 3) {
            zmin = std::min(zmin, rest[i]);
            zmax = std::max(zmax, rest[i]);
        }
        stab::runtime::FixedSet base;
        base.a = {-1e30, -1e30, -1e30};
        base.b = {1e30, 1e30, zmin + 0.01 * (zmax - zmin)};
        scene.fixed.push_back(base);
    }
    auto created = stab::runtime::Simulation::create(loaded.value().model(), scene);
    if (!created.ok()) {
        std::fprintf(stderr, "%s\n", created.error().message.c_str());
        return 1;
    }
    stab::runtime::Simulation& sim = created.value();

    std::printf("model: %zu nodes, %zu tets, %zu constraints, dt = %g s\n", sim.node_count(), sim.tet_count(),
                sim.constraint_count(), sim.dt());
    const stab::runtime::StepStatus status = sim.advance(steps);
    double lowest = 0;
    for (std::size_t i = 0; i < sim.node_count(); ++i)
        lowest = std::min(lowest, sim.positions()[3 * i + 2] - rest[3 * i + 2]);
    const auto& t = sim.totals();
    std::printf("%lld steps (%g s simulated): %s\n", static_cast<long long>(t.steps), sim.time(),
                std::string(stab::runtime::step_status_name(status)).c_str());
    std::printf("largest downward displacement %g m, worst constraint violation %g\n", -lowest,
                t.max_violation);
    std::printf("%.3g us per step (forces %.3g, projection %.3g)\n", 1e6 * t.times.total / double(t.steps),
                1e6 * t.times.forces / double(t.steps), 1e6 * t.times.treatment / double(t.steps));
    return stab::runtime::is_failure(status) ? 1 : 0;
}
