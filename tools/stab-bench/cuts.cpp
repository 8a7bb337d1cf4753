// SPDX-License-Identifier: MIT
#include "cuts.hpp"

#include <algorithm>

#include "bench_core.hpp"

namespace stab::bench {

bool has_cuts(const runtime::Scene& scene) { return !scene.cuts.empty() || scene.blade.size() >= 2; }

bool follow_cuts(runtime::Simulation& sim, const CutPolicy& policy, std::size_t& cuts_seen,
                 std::string& error) {
    if (sim.cut_reports().size() == cuts_seen)
        return true;
    cuts_seen = sim.cut_reports().size();
    if (!policy.lower_dt)
        return true;
    const auto fixed = sim.fixed_mask();
    const LambdaMax global = global_lambda_max(sim.model(), {fixed.begin(), fixed.end()});
    const double critical = stable_step(global.lambda_max, sim.scene().integrator, sim.scene().damping, 1.0);
    const double dt = std::min(sim.dt(), policy.fraction * critical);
    if (dt == sim.dt())
        return true;
    auto r = sim.set_dt(dt);
    if (r.ok())
        return true;
    // A run held to the element bound (not forced): the largest step the bound certifies.
    double w2 = 0;
    for (double w : sim.model().omega2)
        w2 = std::max(w2, w);
    r = sim.set_dt(std::min(dt, 0.9 * stable_step(w2, sim.scene().integrator, sim.scene().damping, 1.0)));
    if (!r.ok())
        error = r.error().message;
    return r.ok();
}

}  // namespace stab::bench
