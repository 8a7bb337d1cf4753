// SPDX-License-Identifier: MIT
#pragma once
/// Writers for ParaView: the classified mesh of a bake and the time series of a run.
/// Present only in builds with STAB_WITH_VTK (see stab/config.hpp).
///
/// Why VTK XML (.vtu, appended raw binary, LZ4-compressed): ParaView opens it with
/// vtkXMLUnstructuredGridReader without plugins, it is compact, and it keeps the exact doubles.
/// The classified file is written atomically (temporary file in the same directory, then a
/// rename), so a failed write never leaves a half-written file nor touches an existing one.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "stab/cache/model.hpp"
#include "stab/config.hpp"
#include "stab/core/types.hpp"

#if STAB_WITH_VTK

namespace stab::mesh {

/// Geometric measures of every element (volume, dihedral angles, edge ratio), #tets long each,
/// as the bake computes them: the type of stab/core/types.hpp.
using ElementMeasures = stab::ElementMeasures;

/// Write `mesh` with the bake's per-element results as `out` (a .vtu file), for ParaView.
/// Cell arrays (the table in docs/mesh-formats.md): shape_class (UInt8),
/// omega2_max (Float64, 1/s²), dt_crit (Float64, s, c/√omega2_max with
/// c = model.info.stability_radius), filtered_modes (UInt8), constraint_kind (UInt8),
/// volume (Float64, m³), min_dihedral_deg, max_dihedral_deg (Float64, degrees),
/// edge_ratio (Float64). Field data: shape_class_names and constraint_kind_names (string
/// arrays, index = code), dt, stability_radius, safety, omega2_limit (one Float64 each).
/// Point array fixed (UInt8) when model.fixed or, failing that, mesh.fixed is non-empty.
/// `model` must hold the mesh's #tets (and, if given, #nodes) in the mesh's order.
/// Throws stab::Exception on mismatched sizes or a failed write; `out` is then left as it was.
void write_classified_vtu(const std::filesystem::path& out, const TetMesh& mesh, const cache::Model& model,
                          const ElementMeasures& measures);

/// Writes the frames of a simulation as `<dir>/<basename>_000000.vtu`, ... and, on finish(),
/// the ParaView collection `<dir>/<basename>.pvd` that lists each frame with its time.
/// The topology is built once and reused; each frame copies only the per-frame arrays.
/// Not thread-safe; one writer per series.
class PvdSeriesWriter {
public:
    /// A series of a mesh with `node_count` nodes and the tets `tets` (#tets × 4, flat, node
    /// indices). Creates `dir` if missing. Throws stab::Exception on an index out of range or a
    /// directory that cannot be created.
    PvdSeriesWriter(const std::filesystem::path& dir, std::string basename,
                    std::span<const std::int32_t> tets, std::size_t node_count);

    /// The series of a baked model (its rest positions and tets); every frame also holds the
    /// model's filtered_modes (see set_filtered_modes()).
    PvdSeriesWriter(const std::filesystem::path& dir, std::string basename, const cache::Model& model);

    /// Writes the .pvd if frames were written and finish() was not called (errors swallowed:
    /// call finish() to see them).
    ~PvdSeriesWriter();

    PvdSeriesWriter(const PvdSeriesWriter&) = delete;
    PvdSeriesWriter& operator=(const PvdSeriesWriter&) = delete;
    PvdSeriesWriter(PvdSeriesWriter&&) noexcept;
    PvdSeriesWriter& operator=(PvdSeriesWriter&&) noexcept;

    /// Write one frame at simulated `time` (s). `positions`, `displacement`, `velocity`:
    /// #nodes × 3, flat (x, y, z per node), m, m and m/s; `shape_class`: #tets ShapeClass codes;
    /// `constraint_violation`: #tets, the element's largest relative constraint violation
    /// (dimensionless, 0 where unconstrained). Any span but `positions` may be empty, and the
    /// array is then left out of the frame. Throws stab::Exception on a wrong length or a failed
    /// write.
    void write_frame(double time, std::span<const double> positions, std::span<const double> displacement,
                     std::span<const double> velocity, std::span<const std::uint8_t> shape_class,
                     std::span<const double> constraint_violation);

    /// Change the mesh for the frames that follow (a cut adds nodes and tets; each frame is its
    /// own .vtu, so the series may change topology). Same checks as the constructor.
    void set_mesh(std::span<const std::int32_t> tets, std::size_t node_count);

    /// Per-tet count of filtered modes (#tets, 0: unfiltered), written as the cell array
    /// `filtered_modes` in every frame from now on, until set_mesh() drops it (call this again
    /// after set_mesh()). Every frame also holds the field data `shape_class_names`. Throws
    /// stab::Exception on a wrong length.
    void set_filtered_modes(std::span<const std::uint8_t> filtered_modes);

    /// Write (atomically) the .pvd collection of the frames so far; returns its path. May be
    /// called again after more frames. Throws stab::Exception when the file cannot be written.
    std::filesystem::path finish();

    /// Frames written so far.
    std::size_t frame_count() const;

    /// Path of the collection file, `<dir>/<basename>.pvd`.
    std::filesystem::path pvd_path() const;

private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
};

}  // namespace stab::mesh

#endif  // STAB_WITH_VTK
