// SPDX-License-Identifier: MIT
#include "prepare.hpp"

#include <algorithm>

#include "stab/bake/validate.hpp"
#include "stab/core/log.hpp"
#include "stab/mesh/read.hpp"
#include "terminal.hpp"

namespace stab::tools {

bake::Settings bake_settings(const Scene& scene) {
    bake::Settings s = scene.bake;
    try {
        bake::check_settings(s);
    } catch (const Exception& e) {
        throw UsageError(e.what());
    }
    return s;
}

Prepared prepare(const Scene& scene, const ProgressSink& progress) {
    auto settings = bake_settings(scene);  // bad options fail before the mesh is read
    settings.progress = progress;
    Prepared p;
    p.mesh = mesh::read_mesh(scene.mesh);
    const auto report = bake::validate(p.mesh, scene.validate);
    for (const auto& w : report.warnings)
        log(LogLevel::warning, w);
    if (report.reoriented)
        log(LogLevel::warning, std::to_string(report.reoriented) + " inverted tets reoriented");
    std::vector<double> pts(3 * p.mesh.points.size());
    for (std::size_t i = 0; i < p.mesh.points.size(); ++i)
        for (int k = 0; k < 3; ++k)
            pts[3 * i + static_cast<std::size_t>(k)] = p.mesh.points[i][k];
    try {  // a step at which the filter limit over- or underflows is a bad option: refused now
        bake::check_step(p.mesh, settings);
    } catch (const Exception& e) {
        throw UsageError(e.what());
    }
    const auto mask = fixed_mask(scene, pts, p.mesh.fixed);
    if (std::any_of(mask.begin(), mask.end(), [](auto f) { return f != 0; }))
        p.mesh.fixed = mask;
    p.model = bake::bake(p.mesh, settings, &p.summary, &p.measures);
    return p;
}

}  // namespace stab::tools
