// SPDX-License-Identifier: MIT
#include "selective_mass.hpp"

#include <algorithm>
#include <cmath>

#include "stab/element/element.hpp"
#include "element_store.hpp"

namespace stab::runtime::detail {

std::unique_ptr<SelectiveMass> SelectiveMass::create(const Model& model, const SelectiveMassScaling& s,
                                                     std::span<const double> mass,
                                                     std::span<const double> inv_mass, std::string& error) {
    const std::size_t nt = model.tet_count(), n = model.node_count();
    if (s.beta.size() != s.elements.size()) {
        error = "selective mass scaling: " + std::to_string(s.elements.size()) + " elements but " +
                std::to_string(s.beta.size()) + " beta values";
        return nullptr;
    }
    if (!(s.cg_tolerance > 0) || s.cg_max_iterations < 1) {
        error = "selective mass scaling: cg_tolerance must be > 0 and cg_max_iterations >= 1";
        return nullptr;
    }
    std::unique_ptr<SelectiveMass> sm(new SelectiveMass());
    sm->m_tolerance = s.cg_tolerance;
    sm->m_max_iterations = s.cg_max_iterations;
    std::vector<std::int32_t> local(n, -1);
    std::vector<std::uint8_t> seen(nt, 0);
    const double rho = model.info.material.density;
    for (std::size_t k = 0; k < s.elements.size(); ++k) {
        const std::int32_t e = s.elements[k];
        if (e < 0 || static_cast<std::size_t>(e) >= nt) {
            error = "selective mass scaling: element " + std::to_string(e) +
                    " is out of range (the model has " + std::to_string(nt) + " tets)";
            return nullptr;
        }
        if (seen[static_cast<std::size_t>(e)]++) {
            error = "selective mass scaling: element " + std::to_string(e) + " is listed twice";
            return nullptr;
        }
        if (!(s.beta[k] >= 0) || !std::isfinite(s.beta[k])) {
            error = "selective mass scaling: element " + std::to_string(e) + " has beta " +
                    std::to_string(s.beta[k]) + " (must be finite and >= 0)";
            return nullptr;
        }
        if (s.beta[k] == 0)
            continue;
        const double me = element::corner_mass(
            std::abs(element::signed_volume(rest_corners(model, static_cast<std::size_t>(e)))), rho);
        Element el{};
        el.weight = s.beta[k] * me;
        for (int j = 0; j < 4; ++j) {
            const auto node = static_cast<std::size_t>(
                model.tets[4 * static_cast<std::size_t>(e) + static_cast<std::size_t>(j)]);
            sm->m_all[j].push_back(static_cast<std::int32_t>(node));
            if (inv_mass[node] == 0) {
                el.corner[j] = -1;
                continue;
            }
            if (local[node] < 0) {
                local[node] = static_cast<std::int32_t>(sm->m_nodes.size());
                sm->m_nodes.push_back(static_cast<std::int32_t>(node));
                sm->m_mass.push_back(mass[node]);
                sm->m_inv_mass.push_back(inv_mass[node]);
            }
            el.corner[j] = local[node];
        }
        sm->m_elements.push_back(el);
    }
    const std::size_t nl = sm->m_nodes.size();
    std::vector<double> diag(sm->m_mass);
    for (const Element& el : sm->m_elements)
        for (int j = 0; j < 4; ++j)
            if (el.corner[j] >= 0)
                diag[static_cast<std::size_t>(el.corner[j])] += 0.75 * el.weight;
    sm->m_inv_diag.resize(3 * nl);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            sm->m_inv_diag[3 * i + static_cast<std::size_t>(a)] = 1.0 / diag[i];
    sm->m_rhs.resize(3 * nl);
    sm->m_y.resize(3 * nl);
    sm->m_correction.assign(3 * nl, 0.0);
    return sm;
}

void SelectiveMass::apply(const double* p, double* q) const noexcept {
    const std::size_t nl = m_nodes.size();
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            q[3 * i + static_cast<std::size_t>(a)] = m_mass[i] * p[3 * i + static_cast<std::size_t>(a)];
    for (const Element& el : m_elements) {
        double mean[3] = {0, 0, 0};
        for (int j = 0; j < 4; ++j)
            if (el.corner[j] >= 0)
                for (int a = 0; a < 3; ++a)
                    mean[a] +=
                        0.25 * p[3 * static_cast<std::size_t>(el.corner[j]) + static_cast<std::size_t>(a)];
        for (int j = 0; j < 4; ++j) {
            if (el.corner[j] < 0)
                continue;
            const std::size_t c = 3 * static_cast<std::size_t>(el.corner[j]);
            for (int a = 0; a < 3; ++a)
                q[c + static_cast<std::size_t>(a)] +=
                    el.weight * (p[c + static_cast<std::size_t>(a)] - mean[a]);
        }
    }
}

bool SelectiveMass::solve(std::span<const double> f, const Vec3d& gravity, int& iterations) noexcept {
    const std::size_t nl = m_nodes.size();
    if (nl == 0)
        return true;
    m_lumped.resize(3 * nl);
    for (std::size_t i = 0; i < nl; ++i) {
        const std::size_t g = 3 * static_cast<std::size_t>(m_nodes[i]);
        for (std::size_t a = 0; a < 3; ++a) {
            m_lumped[3 * i + a] = m_inv_mass[i] * f[g + a] + gravity[a];
            m_rhs[3 * i + a] = m_mass[i] * m_lumped[3 * i + a];
            // Warm start: the lumped acceleration plus the last step's correction.
            m_y[3 * i + a] = m_lumped[3 * i + a] + (m_have_correction ? m_correction[3 * i + a] : 0.0);
        }
    }
    PcgResult r;
    try {
        r = pcg([this](const double* p, double* q) { apply(p, q); }, m_inv_diag, m_rhs, m_y, m_tolerance,
                m_max_iterations, m_work);
    } catch (...) {
        return false;
    }
    iterations += r.iterations;
    for (std::size_t j = 0; j < 3 * nl; ++j)
        m_correction[j] = m_y[j] - m_lumped[j];
    m_have_correction = r.converged;
    return r.converged;
}

double SelectiveMass::added_kinetic_energy(std::span<const double> v) const noexcept {
    double e = 0;
    for (std::size_t k = 0; k < m_elements.size(); ++k) {
        double mean[3] = {0, 0, 0};
        for (int j = 0; j < 4; ++j)
            for (std::size_t a = 0; a < 3; ++a)
                mean[a] += 0.25 * v[3 * static_cast<std::size_t>(m_all[j][k]) + a];
        double s = 0;
        for (int j = 0; j < 4; ++j)
            for (std::size_t a = 0; a < 3; ++a) {
                const double d = v[3 * static_cast<std::size_t>(m_all[j][k]) + a] - mean[a];
                s += d * d;
            }
        e += 0.5 * m_elements[k].weight * s;
    }
    return e;
}

}  // namespace stab::runtime::detail
