// SPDX-License-Identifier: MIT
// TetGen .node / .ele reader. Points are numbered consecutively from 0 or 1 (the first point
// number in the .node file decides, as TetGen's -z switch does) and the .ele indices use the
// same base. Attributes and boundary markers are read past; '#' starts a comment.

#include <string>

#include "text_reader.hpp"

namespace stab::mesh::detail {

namespace {

/// `file` with its extension swapped for `ext`, matching the case of the given extension.
std::filesystem::path sibling(const std::filesystem::path& file, std::string ext) {
    const std::string given = file.extension().string();
    const bool upper = given.size() > 1 && std::isupper(static_cast<unsigned char>(given[1]));
    if (upper)
        for (auto& c : ext)
            c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    std::filesystem::path out = file;
    out.replace_extension(ext);
    return out;
}

}  // namespace

TetMesh read_tetgen(const std::filesystem::path& file) {
    const bool given_node = lower_extension(file) == ".node";
    const std::filesystem::path node_file = given_node ? file : sibling(file, ".node");
    const std::filesystem::path ele_file = given_node ? sibling(file, ".ele") : file;
    check_input_file(file);
    std::error_code ec;
    if (!std::filesystem::exists(given_node ? ele_file : node_file, ec))
        fail(file, "a TetGen mesh needs both files: " + (given_node ? ele_file : node_file).string() +
                       " not found");

    TetMesh mesh;
    mesh.source = file.string();

    const std::string node_text = read_file(node_file);
    Tokenizer nodes(node_file, node_text, '#');
    if (nodes.at_end())
        nodes.fail_here("empty file: not a TetGen .node file");
    const std::size_t n = nodes.next_count("number of points", 8);
    check_point_count(node_file, nodes.line(), n);
    const auto dim = nodes.next_int("dimension");
    if (dim != 3)
        nodes.fail("dimension " + std::to_string(dim) + ", expected 3 (a 3D TetGen .node file)");
    const auto attributes = nodes.next_count("number of point attributes", 2);
    const auto markers = nodes.next_int("number of boundary markers (0 or 1)", 0, 1);
    std::int64_t base = 0;
    mesh.points.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        const auto number = nodes.next_int("point number");
        if (i == 0) {
            if (number != 0 && number != 1)
                nodes.fail("the first point is numbered " + std::to_string(number) + ", expected 0 or 1");
            base = number;
        } else if (number != base + static_cast<std::int64_t>(i)) {
            nodes.fail("point number " + std::to_string(number) + ", expected " +
                       std::to_string(base + static_cast<std::int64_t>(i)) +
                       " (TetGen numbers points consecutively)");
        }
        const double x = nodes.next_double("x coordinate");
        const double y = nodes.next_double("y coordinate");
        const double z = nodes.next_double("z coordinate");
        mesh.points.push_back({x, y, z});
        for (std::size_t a = 0; a < attributes; ++a)
            nodes.next_double("point attribute");
        if (markers)
            nodes.next_int("boundary marker");
    }
    if (!nodes.at_end())
        nodes.fail("data after the last of the " + std::to_string(n) +
                   " points: " + printable(nodes.next("")));

    const std::string ele_text = read_file(ele_file);
    Tokenizer eles(ele_file, ele_text, '#');
    if (eles.at_end())
        eles.fail_here("empty file: not a TetGen .ele file");
    const std::size_t m = eles.next_count("number of tetrahedra", 10);
    const auto corners = eles.next_int("nodes per tetrahedron");
    if (corners != 4)
        eles.fail(std::to_string(corners) +
                  " nodes per tetrahedron: stab reads linear (4-node) "
                  "tetrahedra only");
    const auto tet_attributes = eles.next_count("number of tetrahedron attributes", 2);
    mesh.tets.reserve(m);
    const auto lo = base;
    const auto hi = base + static_cast<std::int64_t>(n) - 1;
    for (std::size_t e = 0; e < m; ++e) {
        const auto number = eles.next_int("tetrahedron number");
        std::array<std::int32_t, 4> tet{};
        for (auto& index : tet) {
            const auto p = eles.next_int("point index");
            if (p < lo || p > hi)
                eles.fail("tetrahedron " + std::to_string(number) + " refers to point " + std::to_string(p) +
                          ", outside the points " + std::to_string(lo) + ".." + std::to_string(hi) + " of " +
                          node_file.filename().string());
            index = static_cast<std::int32_t>(p - base);
        }
        mesh.tets.push_back(tet);
        for (std::size_t a = 0; a < tet_attributes; ++a)
            eles.next_double("tetrahedron attribute");
    }
    if (!eles.at_end())
        eles.fail("data after the last of the " + std::to_string(m) +
                  " tetrahedra: " + printable(eles.next("")));
    if (mesh.tets.empty())
        eles.fail_here("no tetrahedra");
    return mesh;
}

}  // namespace stab::mesh::detail
