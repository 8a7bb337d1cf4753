#include "element_store.hpp"

namespace stab::runtime::detail {

element::Corners rest_corners(const Model& model, std::size_t e) {
    element::Corners c;
    for (int k = 0; k < 4; ++k)
        for (int a = 0; a < 3; ++a)
            c(a, k) = model.rest_positions[3 * static_cast<std::size_t>(model.tets[4 * e + static_cast<std::size_t>(k)]) + static_cast<std::size_t>(a)];
    return c;
}

bool fill_lane(ElementBlocks& blocks, std::size_t slot, const Model& model, std::size_t e) {
    const element::Corners c = rest_corners(model, e);
    const double vol = element::signed_volume(c);
    if (!(vol > 0)) return false;
    const Eigen::Matrix<double, 4, 3> g = element::shape_gradients(c);
    const std::size_t b = slot / lanes, l = slot % lanes;
    for (std::size_t k = 0; k < 4; ++k) blocks.nodes[(b * 4 + k) * lanes + l] = model.tets[4 * e + k];
    for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t a = 0; a < 3; ++a)
            blocks.grad[(b * 9 + 3 * i + a) * lanes + l] = g(static_cast<int>(i) + 1, static_cast<int>(a));
    blocks.volume[b * lanes + l] = vol;
    blocks.element[b * lanes + l] = static_cast<std::int32_t>(e);
    return true;
}

void clear_lane(ElementBlocks& blocks, std::size_t slot) {
    const std::size_t b = slot / lanes, l = slot % lanes;
    for (std::size_t k = 0; k < 4; ++k) blocks.nodes[(b * 4 + k) * lanes + l] = 0;
    for (std::size_t i = 0; i < 9; ++i) blocks.grad[(b * 9 + i) * lanes + l] = 0.0;
    blocks.volume[b * lanes + l] = 0.0;
    blocks.element[b * lanes + l] = -1;
    for (std::size_t i = 0; i < 4; ++i) blocks.quat[(b * 4 + i) * lanes + l] = i == 0 ? 1.0 : 0.0;
}

void fill_filtered(FilteredElements& filtered, std::size_t i, const Model& model, std::size_t e) {
    const element::Corners c = rest_corners(model, e);
    const Eigen::Matrix<double, 4, 3> g = element::shape_gradients(c);
    for (std::size_t k = 0; k < 4; ++k) {
        filtered.nodes[4 * i + k] = model.tets[4 * e + k];
        for (std::size_t a = 0; a < 3; ++a) filtered.rest[12 * i + 3 * k + a] = c(static_cast<int>(a), static_cast<int>(k));
    }
    for (std::size_t r = 0; r < 3; ++r)
        for (std::size_t a = 0; a < 3; ++a) filtered.grad[9 * i + 3 * r + a] = g(static_cast<int>(r) + 1, static_cast<int>(a));
}

}  // namespace stab::runtime::detail
