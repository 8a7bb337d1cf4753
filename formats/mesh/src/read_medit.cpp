// SPDX-License-Identifier: MIT
// Medit .mesh (ASCII) reader: MeshVersionFormatted, Dimension 3, Vertices (x y z ref) and
// Tetrahedra (four 1-based vertex indices and a ref). Known 0D-2D sections are read past;
// hexahedra, prisms, pyramids and second-order tetrahedra are an error; '#' starts a comment.

#include <algorithm>
#include <string>

#include "text_reader.hpp"

namespace stab::mesh::detail {

namespace {

/// Tokens per entry of the sections that carry nothing stab uses.
int skipped_entry_size(const std::string& keyword) {
    static const std::pair<const char*, int> table[] = {
        {"edges", 3},
        {"triangles", 4},
        {"quadrilaterals", 5},
        {"corners", 1},
        {"ridges", 1},
        {"requiredvertices", 1},
        {"requirededges", 1},
        {"requiredtriangles", 1},
        {"requiredquadrilaterals", 1},
        {"normals", 3},
        {"tangents", 3},
        {"normalatvertices", 2},
        {"tangentatvertices", 2},
        {"normalattrianglevertices", 3},
        {"normalatquadrilateralvertices", 3},
        {"tangentatedges", 3},
        {"requiredtetrahedra", 1},
    };
    for (const auto& [name, size] : table)
        if (keyword == name)
            return size;
    return 0;
}

bool is_other_volume(const std::string& keyword) {
    return keyword == "hexahedra" || keyword == "prisms" || keyword == "pyramids" ||
           keyword == "tetrahedrap2" || keyword == "hexahedraq2";
}

}  // namespace

TetMesh read_medit(const std::filesystem::path& file) {
    const std::string text = read_file(file);
    Tokenizer tok(file, text, '#');
    TetMesh mesh;
    mesh.source = file.string();
    if (tok.at_end())
        tok.fail("empty file: not a Medit .mesh file");
    const auto first = tok.next("MeshVersionFormatted");
    if (first != "MeshVersionFormatted")
        tok.fail("not a Medit .mesh file: expected MeshVersionFormatted, found " + printable(first));
    tok.next_int("mesh version", 1, 4);
    bool have_dimension = false;
    bool have_vertices = false;
    bool have_tets = false;
    while (!tok.at_end()) {
        std::string keyword(tok.next("a keyword"));
        std::transform(keyword.begin(), keyword.end(), keyword.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        if (keyword == "end")
            break;
        if (keyword == "dimension") {
            const auto dim = tok.next_int("dimension");
            if (dim != 3)
                tok.fail("dimension " + std::to_string(dim) + ", expected 3");
            have_dimension = true;
        } else if (keyword == "vertices") {
            if (!have_dimension)
                tok.fail("Vertices before Dimension");
            if (have_vertices)
                tok.fail("a second Vertices section (not supported)");
            const std::size_t n = tok.next_count("number of vertices", 8);
            check_point_count(file, tok.line(), n);
            mesh.points.reserve(n);
            for (std::size_t i = 0; i < n; ++i) {
                const double x = tok.next_double("x coordinate");
                const double y = tok.next_double("y coordinate");
                const double z = tok.next_double("z coordinate");
                tok.next_int("vertex reference");
                mesh.points.push_back({x, y, z});
            }
            have_vertices = true;
        } else if (keyword == "tetrahedra") {
            if (!have_vertices)
                tok.fail("Tetrahedra before Vertices (not supported)");
            if (have_tets)
                tok.fail("a second Tetrahedra section (not supported)");
            const std::size_t m = tok.next_count("number of tetrahedra", 10);
            const auto count = static_cast<std::int64_t>(mesh.points.size());
            mesh.tets.reserve(m);
            for (std::size_t e = 0; e < m; ++e) {
                std::array<std::int32_t, 4> tet{};
                for (auto& index : tet) {
                    const auto v = tok.next_int("vertex index");
                    if (v < 1 || v > count)
                        tok.fail("tetrahedron " + std::to_string(e + 1) + " refers to vertex " +
                                 std::to_string(v) + ", outside 1.." + std::to_string(count));
                    index = static_cast<std::int32_t>(v - 1);
                }
                tok.next_int("tetrahedron reference");
                mesh.tets.push_back(tet);
            }
            have_tets = true;
        } else if (is_other_volume(keyword)) {
            if (tok.next_count("number of elements", 4) != 0)
                tok.fail("section " + keyword + ": stab reads linear tetrahedra only");
        } else if (const int size = skipped_entry_size(keyword); size > 0) {
            const std::size_t k = tok.next_count("number of entries", 2 * static_cast<std::size_t>(size));
            for (std::size_t i = 0; i < k * static_cast<std::size_t>(size); ++i)
                tok.next("an entry value");
        } else {
            tok.fail("unknown Medit keyword " + printable(keyword));
        }
    }
    if (!have_vertices)
        tok.fail_here("end of file without a Vertices section (truncated?)");
    if (mesh.tets.empty())
        tok.fail_here("end of file without Tetrahedra (truncated?)");
    return mesh;
}

}  // namespace stab::mesh::detail
