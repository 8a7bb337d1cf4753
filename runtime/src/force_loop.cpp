// SPDX-License-Identifier: MIT
// The force loop: internal forces of the SIMD blocks and the filtered elements, split over
// threads in contiguous block ranges with one buffer per extra thread (the sum is the same for
// any thread count that gives the same partition), and the product with the last pass's
// corotated stiffness. A force pass refines the elements' rotations (forces.hpp).

#include "impl.hpp"

#include <algorithm>

#if STAB_WITH_TBB
#include <tbb/parallel_for.h>
#endif

namespace stab::runtime {

void Simulation::Impl::partition_blocks() {
    loop.partition.resize(static_cast<std::size_t>(loop.threads) + 1);
    for (int i = 0; i <= loop.threads; ++i)
        loop.partition[static_cast<std::size_t>(i)] =
            blocks.block_count * static_cast<std::size_t>(i) / static_cast<std::size_t>(loop.threads);
    loop.thread_force.assign(static_cast<std::size_t>(loop.threads - 1), std::vector<double>(3 * n, 0.0));
    loop.thread_energy.assign(static_cast<std::size_t>(loop.threads), 0.0);
}

void Simulation::Impl::reset_rotations() {
    if (!scene.corotational)
        return;
    for (std::size_t b = 0; b < blocks.block_count; ++b)
        for (std::size_t i = 0; i < 4; ++i)
            for (std::size_t l = 0; l < detail::lanes; ++l)
                blocks.quat[(b * 4 + i) * detail::lanes + l] = i == 0 ? 1.0 : 0.0;
    for (std::size_t e = 0; e < filtered.count; ++e)
        for (std::size_t i = 0; i < 4; ++i)
            filtered.quat[4 * e + i] = i == 0 ? 1.0 : 0.0;
    detail::block_rotations(blocks, x.data(), 40);
    detail::filtered_rotations(filtered, x.data(), 40);
}

template <class Kernel>
void Simulation::Impl::over_blocks(double* out, Kernel&& kernel) {
    if (loop.threads == 1) {
        std::fill_n(out, 3 * n, 0.0);
        kernel(std::size_t{0}, std::size_t{0}, blocks.block_count, out);
        return;
    }
#if STAB_WITH_TBB
    loop.arena->execute([&] {
        tbb::parallel_for(
            0, loop.threads,
            [&](int i) {
                double* buf = i == 0 ? out : loop.thread_force[static_cast<std::size_t>(i - 1)].data();
                std::fill_n(buf, 3 * n, 0.0);
                const auto k = static_cast<std::size_t>(i);
                kernel(k, loop.partition[k], loop.partition[k + 1], buf);
            },
            tbb::static_partitioner());
        // Reduce the buffers into out, in node ranges.
        const std::size_t len = 3 * n;
        tbb::parallel_for(
            0, loop.threads,
            [&](int i) {
                const std::size_t b =
                    len * static_cast<std::size_t>(i) / static_cast<std::size_t>(loop.threads);
                const std::size_t e =
                    len * static_cast<std::size_t>(i + 1) / static_cast<std::size_t>(loop.threads);
                for (const auto& buf : loop.thread_force)
                    for (std::size_t j = b; j < e; ++j)
                        out[j] += buf[j];
            },
            tbb::static_partitioner());
    });
#endif
}

double Simulation::Impl::internal(double* out, int iterations) {
    const bool corot = scene.corotational;
    over_blocks(out, [&](std::size_t k, std::size_t begin, std::size_t end, double* buf) {
        loop.thread_energy[k] =
            detail::block_forces(blocks, begin, end, x.data(), buf, lame, corot, iterations);
    });
    double e = 0;
    for (double te : loop.thread_energy)
        e += te;
    return e + detail::filtered_forces(filtered, x.data(), out, corot, iterations);
}

void Simulation::Impl::forces() {
    elastic = internal(f.data(), scene.rotation_iterations);
    ++force_passes;
    for (const NodalLoad& l : loads)
        for (int a = 0; a < 3; ++a)
            f[3 * static_cast<std::size_t>(l.node) + a] += l.force[a];
    forces_valid = true;
}

void Simulation::Impl::stiffness_product(const double* w, double* out) {
    const bool corot = scene.corotational;
    over_blocks(out, [&](std::size_t, std::size_t begin, std::size_t end, double* buf) {
        detail::block_product(blocks, begin, end, w, buf, lame, corot);
    });
    detail::filtered_product(filtered, w, out, corot);
}

void Simulation::Impl::save_rotations(detail::RotationState& saved) const {
    saved.block_quat = blocks.quat;
    saved.filtered_quat = filtered.quat;
    saved.filtered_rotation = filtered.rotation;
}

void Simulation::Impl::restore_rotations(const detail::RotationState& saved) noexcept {
    std::copy(saved.block_quat.begin(), saved.block_quat.end(), blocks.quat.begin());
    std::copy(saved.filtered_quat.begin(), saved.filtered_quat.end(), filtered.quat.begin());
    std::copy(saved.filtered_rotation.begin(), saved.filtered_rotation.end(), filtered.rotation.begin());
}

}  // namespace stab::runtime
