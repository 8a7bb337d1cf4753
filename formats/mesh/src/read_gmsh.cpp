// SPDX-License-Identifier: MIT
// Gmsh .msh reader, ASCII format versions 2.x and 4.1.
//
// Only $MeshFormat, $Nodes and $Elements are interpreted; every other section is skipped to its
// $End line. Node tags may be any (sparse, unordered) positive integers: they are mapped to
// 0-based indices in the order the nodes appear. Elements of dimension 0 to 2 (the boundary and
// physical-group elements Gmsh writes along with the volume) are skipped; any 3D element other
// than the linear tetrahedron (type 4) is an error, since skipping it would silently change
// the body.

#include <array>
#include <string>

#include "stab/core/log.hpp"
#include "text_reader.hpp"

namespace stab::mesh::detail {

namespace {

struct ElementType {
    int nodes;
    int dim;
    const char* name;
};

/// Gmsh element types 1..31, 92, 93 (Gmsh reference manual, "MSH file format").
const ElementType* element_type(std::int64_t type) {
    static constexpr std::array<ElementType, 32> table = {{
        {0, -1, ""},
        {2, 1, "2-node line"},
        {3, 2, "3-node triangle"},
        {4, 2, "4-node quadrangle"},
        {4, 3, "4-node tetrahedron"},
        {8, 3, "8-node hexahedron"},
        {6, 3, "6-node prism"},
        {5, 3, "5-node pyramid"},
        {3, 1, "3-node line"},
        {6, 2, "6-node triangle"},
        {9, 2, "9-node quadrangle"},
        {10, 3, "10-node tetrahedron"},
        {27, 3, "27-node hexahedron"},
        {18, 3, "18-node prism"},
        {14, 3, "14-node pyramid"},
        {1, 0, "point"},
        {8, 2, "8-node quadrangle"},
        {20, 3, "20-node hexahedron"},
        {15, 3, "15-node prism"},
        {13, 3, "13-node pyramid"},
        {9, 2, "9-node incomplete triangle"},
        {10, 2, "10-node triangle"},
        {12, 2, "12-node incomplete triangle"},
        {15, 2, "15-node triangle"},
        {15, 2, "15-node incomplete triangle"},
        {21, 2, "21-node triangle"},
        {4, 1, "4-node line"},
        {5, 1, "5-node line"},
        {6, 1, "6-node line"},
        {20, 3, "20-node tetrahedron"},
        {35, 3, "35-node tetrahedron"},
        {56, 3, "56-node tetrahedron"},
    }};
    static constexpr ElementType hex64{64, 3, "64-node hexahedron"};
    static constexpr ElementType hex125{125, 3, "125-node hexahedron"};
    if (type >= 1 && type < static_cast<std::int64_t>(table.size()))
        return &table[static_cast<std::size_t>(type)];
    if (type == 92)
        return &hex64;
    if (type == 93)
        return &hex125;
    return nullptr;
}

constexpr std::int64_t gmsh_tet = 4;

class GmshReader {
public:
    GmshReader(const std::filesystem::path& file, std::string_view text) : m_tok(file, text, 0) {
        m_mesh.source = file.string();
    }

    TetMesh read() {
        if (m_tok.at_end())
            m_tok.fail("empty file: not a Gmsh .msh file");
        const auto first = m_tok.next("$MeshFormat");
        if (first != "$MeshFormat")
            m_tok.fail("not a Gmsh .msh file: expected $MeshFormat, found " + printable(first));
        read_format();
        bool have_nodes = false;
        bool have_elements = false;
        while (!m_tok.at_end()) {
            const auto section = m_tok.next("a section");
            if (section == "$Nodes") {
                if (have_nodes)
                    m_tok.fail("a second $Nodes section (not supported)");
                m_v4 ? read_nodes_v4() : read_nodes_v2();
                m_tags.finalize();
                if (m_tags.has_duplicate)
                    m_tok.fail("$Nodes defines node tag " + std::to_string(m_tags.duplicate) +
                               " more than once");
                expect("$EndNodes");
                have_nodes = true;
            } else if (section == "$Elements") {
                if (!have_nodes)
                    m_tok.fail("$Elements before $Nodes (not supported)");
                if (have_elements)
                    m_tok.fail("a second $Elements section (not supported)");
                m_v4 ? read_elements_v4() : read_elements_v2();
                expect("$EndElements");
                have_elements = true;
            } else if (section.size() > 1 && section[0] == '$' && !section.starts_with("$End")) {
                skip_section(section);
            } else {
                m_tok.fail("expected a section ($Nodes, $Elements, ...), found " + printable(section));
            }
        }
        if (!have_nodes)
            m_tok.fail_here("end of file without a $Nodes section (truncated?)");
        if (!have_elements)
            m_tok.fail_here("end of file without an $Elements section (truncated?)");
        if (m_mesh.tets.empty())
            m_tok.fail_here("no tetrahedra (element type 4) in $Elements");
        if (m_ignored > 0)
            log(LogLevel::info, m_tok.file().string() + ": ignored " + std::to_string(m_ignored) +
                                    " point, line and surface elements (only tetrahedra are used)");
        return std::move(m_mesh);
    }

private:
    void expect(std::string_view keyword) {
        const auto token = m_tok.next(keyword);
        if (token != keyword)
            m_tok.fail("expected " + std::string(keyword) + ", found " + printable(token) +
                       " (a count does not match the data?)");
    }

    void read_format() {
        const auto version = m_tok.next("the format version");
        const auto file_type = m_tok.next_int("the file type (0 ASCII, 1 binary)");
        if (file_type == 1)
            m_tok.fail(
                "binary .msh not supported, save as ASCII (Gmsh option Mesh.Binary=0, "
                "or untick 'Binary' in the .msh export dialog)");
        if (file_type != 0)
            m_tok.fail("file type " + std::to_string(file_type) + " is neither 0 (ASCII) nor 1 (binary)");
        m_tok.next_int("the data size");
        if (version == "4.1") {
            m_v4 = true;
        } else if (version == "2" || version == "2.0" || version == "2.1" || version == "2.2") {
            m_v4 = false;
        } else if (version == "4" || version == "4.0") {
            m_tok.fail("Gmsh format 4.0 is not supported: save as 4.1 or 2.2");
        } else {
            m_tok.fail("Gmsh format version " + printable(version) + " is not supported (2.2 and 4.1 are)");
        }
        expect("$EndMeshFormat");
    }

    void skip_section(std::string_view section) {
        const std::size_t start = m_tok.line();
        const std::string end = "$End" + std::string(section.substr(1));
        while (!m_tok.at_end())
            if (m_tok.next(end) == end)
                return;
        detail::fail_at(m_tok.file(), start,
                        "section " + std::string(section) + " has no " + end + " (truncated?)");
    }

    void add_node(std::int64_t tag) {
        const double x = m_tok.next_double("node x coordinate");
        const double y = m_tok.next_double("node y coordinate");
        const double z = m_tok.next_double("node z coordinate");
        m_tags.add(tag, static_cast<std::int32_t>(m_mesh.points.size()));
        m_mesh.points.push_back({x, y, z});
    }

    void read_nodes_v2() {
        const std::size_t n = m_tok.next_count("number of nodes", 8);
        check_point_count(m_tok.file(), m_tok.line(), n);
        m_mesh.points.reserve(n);
        for (std::size_t i = 0; i < n; ++i)
            add_node(m_tok.next_int("node tag"));
    }

    void read_nodes_v4() {
        const std::size_t blocks = m_tok.next_count("number of node entity blocks", 8);
        const std::size_t n = m_tok.next_count("number of nodes", 8);
        check_point_count(m_tok.file(), m_tok.line(), n);
        m_tok.next_int("minimum node tag");
        m_tok.next_int("maximum node tag");
        m_mesh.points.reserve(n);
        std::vector<std::int64_t> block_tags;
        for (std::size_t b = 0; b < blocks; ++b) {
            const auto dim = m_tok.next_int("entity dimension", 0, 3);
            m_tok.next_int("entity tag");
            const auto parametric = m_tok.next_int("parametric flag", 0, 1);
            const std::size_t k = m_tok.next_count("number of nodes in the block", 8);
            if (k > n - m_mesh.points.size())
                m_tok.fail("node blocks hold more than the " + std::to_string(n) +
                           " nodes the $Nodes header declares");
            block_tags.resize(k);
            for (auto& tag : block_tags)
                tag = m_tok.next_int("node tag");
            for (const auto tag : block_tags) {
                add_node(tag);
                for (std::int64_t p = 0; p < parametric * dim; ++p)
                    m_tok.next_double("parametric coordinate");
            }
        }
        if (m_mesh.points.size() != n)
            m_tok.fail("the node blocks hold " + std::to_string(m_mesh.points.size()) +
                       " nodes, the $Nodes header declares " + std::to_string(n));
    }

    [[noreturn]] void unsupported(std::int64_t tag, std::int64_t type, const ElementType* info) {
        if (!info)
            m_tok.fail("element " + std::to_string(tag) + " has unknown element type " +
                       std::to_string(type));
        m_tok.fail("element " + std::to_string(tag) + " is a " + info->name + " (type " +
                   std::to_string(type) +
                   "); stab needs linear tetrahedra (type 4): mesh with Mesh.ElementOrder=1 "
                   "and tetrahedra only");
    }

    void read_tet(std::int64_t tag) {
        std::array<std::int32_t, 4> tet{};
        for (auto& index : tet) {
            const auto node_tag = m_tok.next_int("node tag");
            index = m_tags.find(node_tag);
            if (index < 0)
                m_tok.fail("element " + std::to_string(tag) + " refers to node tag " +
                           std::to_string(node_tag) + ", which $Nodes does not define");
        }
        m_mesh.tets.push_back(tet);
    }

    void read_elements_v2() {
        const std::size_t m = m_tok.next_count("number of elements", 10);
        for (std::size_t i = 0; i < m; ++i) {
            const auto tag = m_tok.next_int("element tag");
            const auto type = m_tok.next_int("element type");
            const auto ntags = m_tok.next_count("number of element tags", 2);
            for (std::size_t t = 0; t < ntags; ++t)
                m_tok.next_int("element tag value");
            const ElementType* info = element_type(type);
            if (type == gmsh_tet) {
                read_tet(tag);
            } else if (info && info->dim < 3) {
                for (int k = 0; k < info->nodes; ++k)
                    m_tok.next_int("node tag");
                ++m_ignored;
            } else {
                unsupported(tag, type, info);
            }
        }
    }

    void read_elements_v4() {
        const std::size_t blocks = m_tok.next_count("number of element entity blocks", 8);
        const std::size_t m = m_tok.next_count("number of elements", 4);
        m_tok.next_int("minimum element tag");
        m_tok.next_int("maximum element tag");
        std::size_t seen = 0;
        for (std::size_t b = 0; b < blocks; ++b) {
            m_tok.next_int("entity dimension", 0, 3);
            m_tok.next_int("entity tag");
            const auto type = m_tok.next_int("element type");
            const std::size_t k = m_tok.next_count("number of elements in the block", 4);
            if (k > m - seen)
                m_tok.fail("element blocks hold more than the " + std::to_string(m) +
                           " elements the $Elements header declares");
            seen += k;
            const ElementType* info = element_type(type);
            for (std::size_t i = 0; i < k; ++i) {
                const auto tag = m_tok.next_int("element tag");
                if (type == gmsh_tet) {
                    read_tet(tag);
                } else if (info && info->dim < 3) {
                    for (int j = 0; j < info->nodes; ++j)
                        m_tok.next_int("node tag");
                    ++m_ignored;
                } else {
                    unsupported(tag, type, info);
                }
            }
        }
        if (seen != m)
            m_tok.fail("the element blocks hold " + std::to_string(seen) +
                       " elements, the $Elements header declares " + std::to_string(m));
    }

    Tokenizer m_tok;
    TetMesh m_mesh;
    TagMap m_tags;
    bool m_v4 = false;
    std::size_t m_ignored = 0;
};

}  // namespace

TetMesh read_gmsh(const std::filesystem::path& file) {
    const std::string text = read_file(file);
    return GmshReader(file, text).read();
}

}  // namespace stab::mesh::detail
