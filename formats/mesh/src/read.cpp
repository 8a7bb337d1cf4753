// SPDX-License-Identifier: MIT
#include "stab/mesh/read.hpp"

#include "stab/config.hpp"
#include "text_reader.hpp"

namespace stab::mesh {

TetMesh read_mesh(const std::filesystem::path& file) {
    const std::string ext = detail::lower_extension(file);
    TetMesh mesh;
    if (ext == ".msh") {
        mesh = detail::read_gmsh(file);
    } else if (ext == ".node" || ext == ".ele") {
        mesh = detail::read_tetgen(file);
    } else if (ext == ".mesh") {
        mesh = detail::read_medit(file);
    } else if (ext == ".vtu" || ext == ".vtk") {
#if STAB_WITH_VTK
        mesh = ext == ".vtu" ? detail::read_vtk_xml(file) : detail::read_vtk_legacy(file);
#else
        detail::fail(file,
                     "this build of stab has no VTK (STAB_WITH_VTK=OFF): convert the mesh "
                     "to .msh, .node/.ele or .mesh");
#endif
    } else if (ext == ".meshb") {
        detail::fail(file, "binary Medit (.meshb) is not supported: save as ASCII .mesh");
    } else {
        std::string list;
        for (const auto& e : supported_mesh_extensions())
            list += (list.empty() ? "" : ", ") + e;
        detail::fail(file, "unsupported mesh extension '" + ext + "' (supported: " + list + ")");
    }
    mesh.source = file.string();
    return mesh;
}

std::vector<std::string> supported_mesh_extensions() {
    std::vector<std::string> exts;
#if STAB_WITH_VTK
    exts = {".vtu", ".vtk"};
#endif
    for (const char* e : {".msh", ".node", ".ele", ".mesh"})
        exts.emplace_back(e);
    return exts;
}

}  // namespace stab::mesh
