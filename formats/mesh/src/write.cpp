// SPDX-License-Identifier: MIT
// Classified .vtu and .pvd series writers.
//
// Both build one vtkUnstructuredGrid whose connectivity is handed to VTK as a fixed-size cell
// array (one allocation, no per-cell insertion), and write it as appended raw binary with LZ4
// compression. Every file goes to a temporary name in the target directory first and is
// renamed into place, so readers (ParaView polling a running series included) never see a
// half-written file and a failure leaves the previous file untouched.

#include "stab/mesh/write.hpp"

#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <system_error>

#include <unistd.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkTypeInt32Array.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include "stab/core/error.hpp"
#include "vtk_quiet.hpp"

namespace stab::mesh {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& file, const std::string& what) {
    throw Exception(file.string() + ": " + what);
}

/// Run `write(tmp)` for a temporary path next to `out`, then rename it to `out`. On any
/// failure the temporary file is removed and `out` is left as it was.
void write_atomically(const fs::path& out, const std::function<void(const fs::path&)>& write) {
    static std::atomic<unsigned> counter{0};
    std::error_code ec;
    const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec))
        fail(out, "cannot write: directory " + dir.string() + " does not exist");
    if (fs::is_directory(out, ec))
        fail(out, "cannot write: is a directory");
    std::string tmp_name(1, '.');
    tmp_name += out.filename().string();
    tmp_name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    const fs::path tmp = dir / tmp_name;
    try {
        write(tmp);
        fs::rename(tmp, out, ec);
        if (ec)
            fail(out, "cannot write: rename from " + tmp.string() + " failed: " + ec.message());
    } catch (...) {
        fs::remove(tmp, ec);
        throw;
    }
}

// LZ4 (VTK's vtkLZ4DataCompressor; ParaView reads it): on 10⁶ tets it writes faster than
// zlib's fastest level, for a somewhat larger file.
constexpr int compression_level = 1;

/// Write `grid` to `tmp` (reported as `out`) as appended, LZ4-compressed binary.
void write_grid(vtkUnstructuredGrid* grid, const fs::path& tmp, const fs::path& out) {
    auto writer = vtkSmartPointer<vtkXMLUnstructuredGridWriter>::New();
    detail::VtkMessageCapture capture(writer);
    const std::string name = tmp.string();
    writer->SetFileName(name.c_str());
    writer->SetInputData(grid);
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();
    writer->SetHeaderTypeToUInt64();
    writer->SetCompressorTypeToLZ4();
    writer->SetCompressionLevel(compression_level);
    int ok = 0;
    try {
        ok = writer->Write();
    } catch (const std::exception& e) {
        fail(out, std::string("cannot write: ") + e.what());
    }
    if (!ok || writer->GetErrorCode() != 0 || capture.has_error()) {
        std::string why = capture.first_error();
        if (why.empty() && writer->GetErrorCode() != 0)
            why = std::strerror(static_cast<int>(writer->GetErrorCode()));
        fail(out, "cannot write: " + (why.empty() ? std::string("VTK writer failed") : why));
    }
}

/// The tets as a VTK cell array with 32-bit storage (the indices are int32 anyway): half the
/// bytes of the default 64-bit ids to compress and write.
vtkSmartPointer<vtkCellArray> make_tets(std::span<const std::int32_t> tets, std::size_t node_count,
                                        const fs::path& file) {
    auto connectivity = vtkSmartPointer<vtkTypeInt32Array>::New();
    connectivity->SetNumberOfValues(static_cast<vtkIdType>(tets.size()));
    std::int32_t* ids = connectivity->GetPointer(0);
    for (std::size_t i = 0; i < tets.size(); ++i) {
        if (tets[i] < 0 || static_cast<std::size_t>(tets[i]) >= node_count)
            fail(file, "tet " + std::to_string(i / 4) + " refers to node " + std::to_string(tets[i]) +
                           " of " + std::to_string(node_count));
        ids[i] = tets[i];
    }
    auto offsets = vtkSmartPointer<vtkTypeInt32Array>::New();
    const std::size_t count = tets.size() / 4;
    if (tets.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
        fail(file, "more than 2^31 tet corners: too large for one VTK file with 32-bit offsets");
    offsets->SetNumberOfValues(static_cast<vtkIdType>(count + 1));
    std::int32_t* o = offsets->GetPointer(0);
    for (std::size_t e = 0; e <= count; ++e)
        o[e] = static_cast<std::int32_t>(4 * e);
    auto cells = vtkSmartPointer<vtkCellArray>::New();
    cells->SetData(offsets, connectivity);
    return cells;
}

template <class Array, class T>
vtkSmartPointer<Array> make_array(const char* name, const T* data, std::size_t tuples, int components) {
    auto array = vtkSmartPointer<Array>::New();
    array->SetName(name);
    array->SetNumberOfComponents(components);
    array->SetNumberOfTuples(static_cast<vtkIdType>(tuples));
    if (tuples > 0)
        std::memcpy(array->GetPointer(0), data, tuples * static_cast<std::size_t>(components) * sizeof(T));
    return array;
}

vtkSmartPointer<vtkDoubleArray> make_scalar(const char* name, double value) {
    return make_array<vtkDoubleArray>(name, &value, 1, 1);
}

template <class Name>
vtkSmartPointer<vtkStringArray> make_names(const char* array_name, int count, Name name_of) {
    auto names = vtkSmartPointer<vtkStringArray>::New();
    names->SetName(array_name);
    names->SetNumberOfValues(count);
    for (int i = 0; i < count; ++i)
        names->SetValue(i, std::string(name_of(i)));
    return names;
}

void check_length(const fs::path& file, const char* what, std::size_t got, std::size_t expected) {
    if (got != expected)
        fail(file, std::string(what) + " has " + std::to_string(got) + " values, expected " +
                       std::to_string(expected));
}

}  // namespace

void write_classified_vtu(const fs::path& out, const TetMesh& mesh, const cache::Model& model,
                          const ElementMeasures& measures) {
    const std::size_t nt = mesh.tets.size();
    const std::size_t np = mesh.points.size();
    if (nt == 0 || np == 0)
        fail(out, "cannot write a classified mesh without points and tets");
    static_assert(sizeof(std::array<double, 3>) == 3 * sizeof(double));
    static_assert(sizeof(std::array<std::int32_t, 4>) == 4 * sizeof(std::int32_t));
    check_length(out, "model tets (#tets × 4)", model.tets.size(), 4 * nt);
    if (!model.node_mass.empty())
        check_length(out, "model node_mass", model.node_mass.size(), np);
    check_length(out, "model shape_class", model.shape_class.size(), nt);
    check_length(out, "model omega2", model.omega2.size(), nt);
    check_length(out, "model filtered_modes", model.filtered_modes.size(), nt);
    check_length(out, "model constraint_kind", model.constraint_kind.size(), nt);
    check_length(out, "measures volume", measures.volume.size(), nt);
    check_length(out, "measures min_dihedral_deg", measures.min_dihedral_deg.size(), nt);
    check_length(out, "measures max_dihedral_deg", measures.max_dihedral_deg.size(), nt);
    check_length(out, "measures edge_ratio", measures.edge_ratio.size(), nt);
    const std::vector<std::uint8_t>& fixed = !model.fixed.empty() ? model.fixed : mesh.fixed;
    if (!fixed.empty())
        check_length(out, "fixed", fixed.size(), np);
    if (!model.added_mass.empty())
        check_length(out, "added_mass", model.added_mass.size(), np);

    detail::VtkMessageCapture build_capture;
    auto grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
    auto points = vtkSmartPointer<vtkPoints>::New();
    points->SetData(make_array<vtkDoubleArray>("Points", mesh.points.front().data(), np, 3));
    grid->SetPoints(points);
    const std::span<const std::int32_t> flat(mesh.tets.front().data(), 4 * nt);
    grid->SetCells(VTK_TETRA, make_tets(flat, np, out));

    std::vector<double> dt_crit(nt);
    const double c = model.info.stability_radius;
    for (std::size_t e = 0; e < nt; ++e)
        dt_crit[e] =
            model.omega2[e] > 0 ? c / std::sqrt(model.omega2[e]) : std::numeric_limits<double>::infinity();

    vtkCellData* cd = grid->GetCellData();
    cd->AddArray(make_array<vtkUnsignedCharArray>("shape_class", model.shape_class.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("omega2_max", model.omega2.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("dt_crit", dt_crit.data(), nt, 1));
    cd->AddArray(make_array<vtkUnsignedCharArray>("filtered_modes", model.filtered_modes.data(), nt, 1));
    cd->AddArray(make_array<vtkUnsignedCharArray>("constraint_kind", model.constraint_kind.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("volume", measures.volume.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("min_dihedral_deg", measures.min_dihedral_deg.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("max_dihedral_deg", measures.max_dihedral_deg.data(), nt, 1));
    cd->AddArray(make_array<vtkDoubleArray>("edge_ratio", measures.edge_ratio.data(), nt, 1));
    cd->SetActiveScalars("shape_class");
    if (!fixed.empty())
        grid->GetPointData()->AddArray(make_array<vtkUnsignedCharArray>("fixed", fixed.data(), np, 1));
    if (!model.added_mass.empty())  // the hybrid treatment's mass, where it went
        grid->GetPointData()->AddArray(
            make_array<vtkDoubleArray>("added_mass", model.added_mass.data(), np, 1));

    vtkFieldData* fd = grid->GetFieldData();
    fd->AddArray(make_names("shape_class_names", shape_class_count,
                            [](int i) { return shape_class_name(static_cast<ShapeClass>(i)); }));
    fd->AddArray(make_names("constraint_kind_names", constraint_kind_count,
                            [](int i) { return constraint_kind_name(static_cast<ConstraintKind>(i)); }));
    fd->AddArray(make_scalar("dt", model.info.dt));
    fd->AddArray(make_scalar("stability_radius", model.info.stability_radius));
    fd->AddArray(make_scalar("safety", model.info.safety));
    fd->AddArray(make_scalar("omega2_limit", model.info.omega2_limit));
    if (build_capture.has_error())
        fail(out, "cannot build the VTK grid: " + build_capture.first_error());

    write_atomically(out, [&](const fs::path& tmp) { write_grid(grid, tmp, out); });
}

// ---------------------------------------------------------------------------------------------

struct PvdSeriesWriter::Impl {
    fs::path dir;
    std::string basename;
    std::size_t node_count = 0;
    std::size_t tet_count = 0;
    vtkSmartPointer<vtkUnstructuredGrid> grid;
    vtkSmartPointer<vtkDoubleArray> positions;
    vtkSmartPointer<vtkDoubleArray> displacement;
    vtkSmartPointer<vtkDoubleArray> velocity;
    vtkSmartPointer<vtkUnsignedCharArray> shape_class;
    vtkSmartPointer<vtkDoubleArray> violation;
    vtkSmartPointer<vtkUnsignedCharArray> filtered_modes;
    std::vector<std::pair<double, std::string>> frames;  // time, file name relative to dir
    bool finished = false;
};

namespace {

std::string xml_escaped(std::string_view s) {
    std::string out;
    for (const char ch : s) {
        switch (ch) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            case '\'':
                out += "&apos;";
                break;
            default:
                out += ch;
        }
    }
    return out;
}

std::string shortest(double value) {
    char buffer[64];
    const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, value);
    return ec == std::errc() ? std::string(buffer, end) : std::string("0");
}

/// Copy `data` into `array` (created with `components`), or detach it when `data` is empty.
template <class Array, class T>
void set_frame_array(vtkSmartPointer<Array>& array, vtkFieldData* owner, const char* name,
                     std::span<const T> data, std::size_t tuples, int components, const fs::path& file) {
    if (data.empty()) {
        owner->RemoveArray(name);
        return;
    }
    check_length(file, name, data.size(), tuples * static_cast<std::size_t>(components));
    if (!array) {
        array = vtkSmartPointer<Array>::New();
        array->SetName(name);
        array->SetNumberOfComponents(components);
        array->SetNumberOfTuples(static_cast<vtkIdType>(tuples));
    }
    std::memcpy(array->GetPointer(0), data.data(), data.size() * sizeof(T));
    array->Modified();
    if (!owner->HasArray(name))
        owner->AddArray(array);
}

}  // namespace

PvdSeriesWriter::PvdSeriesWriter(const fs::path& dir, std::string basename,
                                 std::span<const std::int32_t> tets, std::size_t node_count)
    : m_impl(std::make_unique<Impl>()) {
    Impl& s = *m_impl;
    s.dir = dir;
    s.basename = std::move(basename);
    s.node_count = node_count;
    s.tet_count = tets.size() / 4;
    const fs::path pvd = pvd_path();
    if (s.basename.empty() || s.basename.find('/') != std::string::npos)
        fail(pvd, "the series basename must be a non-empty file name without '/'");
    if (tets.size() % 4 != 0)
        fail(pvd, "tets must be #tets × 4 indices");
    if (node_count == 0)
        fail(pvd, "a series needs at least one node");
    std::error_code ec;
    fs::create_directories(dir, ec);
    std::error_code is_dir_ec;
    if (!fs::is_directory(dir, is_dir_ec))
        fail(pvd, "cannot create directory " + dir.string() + ": " + (ec ? ec : is_dir_ec).message());

    detail::VtkMessageCapture capture;
    s.grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
    s.positions = vtkSmartPointer<vtkDoubleArray>::New();
    s.positions->SetNumberOfComponents(3);
    s.positions->SetNumberOfTuples(static_cast<vtkIdType>(node_count));
    s.positions->FillValue(0.0);
    auto points = vtkSmartPointer<vtkPoints>::New();
    points->SetData(s.positions);
    s.grid->SetPoints(points);
    s.grid->SetCells(VTK_TETRA, make_tets(tets, node_count, pvd));
    // The names of the shape_class codes, as in the classified mesh (ParaView's categories).
    s.grid->GetFieldData()->AddArray(make_names("shape_class_names", shape_class_count, [](int i) {
        return shape_class_name(static_cast<ShapeClass>(i));
    }));
}

PvdSeriesWriter::PvdSeriesWriter(const fs::path& dir, std::string basename, const cache::Model& model)
    : PvdSeriesWriter(dir, std::move(basename), model.tets, model.rest_positions.size() / 3) {
    if (!model.filtered_modes.empty())
        set_filtered_modes(model.filtered_modes);
}

void PvdSeriesWriter::set_filtered_modes(std::span<const std::uint8_t> filtered_modes) {
    Impl& s = *m_impl;
    detail::VtkMessageCapture capture;
    set_frame_array(s.filtered_modes, s.grid->GetCellData(), "filtered_modes", filtered_modes, s.tet_count, 1,
                    pvd_path());
}

void PvdSeriesWriter::set_mesh(std::span<const std::int32_t> tets, std::size_t node_count) {
    Impl& s = *m_impl;
    const fs::path pvd = pvd_path();
    if (tets.size() % 4 != 0)
        fail(pvd, "tets must be #tets × 4 indices");
    if (node_count == 0)
        fail(pvd, "a series needs at least one node");
    detail::VtkMessageCapture capture;
    auto cells = make_tets(tets, node_count, pvd);  // checks the indices before anything changes
    s.node_count = node_count;
    s.tet_count = tets.size() / 4;
    s.positions->SetNumberOfTuples(static_cast<vtkIdType>(node_count));
    s.positions->FillValue(0.0);
    s.grid->GetPoints()->Modified();
    s.grid->SetCells(VTK_TETRA, cells);
    // The frame arrays have the old lengths: made again by the next frame.
    for (const char* name : {"displacement", "velocity"})
        s.grid->GetPointData()->RemoveArray(name);
    for (const char* name : {"shape_class", "constraint_violation", "filtered_modes"})
        s.grid->GetCellData()->RemoveArray(name);
    s.displacement = nullptr;
    s.velocity = nullptr;
    s.shape_class = nullptr;
    s.violation = nullptr;
    s.filtered_modes = nullptr;
}

PvdSeriesWriter::~PvdSeriesWriter() {
    if (m_impl && !m_impl->finished && !m_impl->frames.empty()) {
        try {
            finish();
        } catch (...) {  // a destructor must not throw; finish() reports the error to callers
        }
    }
}

PvdSeriesWriter::PvdSeriesWriter(PvdSeriesWriter&&) noexcept = default;
PvdSeriesWriter& PvdSeriesWriter::operator=(PvdSeriesWriter&&) noexcept = default;

void PvdSeriesWriter::write_frame(double time, std::span<const double> positions,
                                  std::span<const double> displacement, std::span<const double> velocity,
                                  std::span<const std::uint8_t> shape_class,
                                  std::span<const double> constraint_violation) {
    Impl& s = *m_impl;
    char number[16];
    std::snprintf(number, sizeof number, "%06zu", s.frames.size());
    const std::string name = s.basename + "_" + number + ".vtu";
    const fs::path file = s.dir / name;
    if (!std::isfinite(time))
        fail(file, "frame time is not finite");
    if (positions.empty())
        fail(file, "a frame needs the positions");
    check_length(file, "positions", positions.size(), 3 * s.node_count);

    detail::VtkMessageCapture capture;
    std::memcpy(s.positions->GetPointer(0), positions.data(), positions.size() * sizeof(double));
    s.positions->Modified();
    s.grid->GetPoints()->Modified();
    set_frame_array(s.displacement, s.grid->GetPointData(), "displacement", displacement, s.node_count, 3,
                    file);
    set_frame_array(s.velocity, s.grid->GetPointData(), "velocity", velocity, s.node_count, 3, file);
    set_frame_array(s.shape_class, s.grid->GetCellData(), "shape_class", shape_class, s.tet_count, 1, file);
    set_frame_array(s.violation, s.grid->GetCellData(), "constraint_violation", constraint_violation,
                    s.tet_count, 1, file);
    s.grid->Modified();
    write_atomically(file, [&](const fs::path& tmp) { write_grid(s.grid, tmp, file); });
    s.frames.emplace_back(time, name);
    s.finished = false;
}

fs::path PvdSeriesWriter::finish() {
    Impl& s = *m_impl;
    const fs::path pvd = pvd_path();
    std::string xml =
        "<?xml version=\"1.0\"?>\n"
        "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
        "  <Collection>\n";
    for (const auto& [time, name] : s.frames)
        xml += "    <DataSet timestep=\"" + shortest(time) + "\" group=\"\" part=\"0\" file=\"" +
               xml_escaped(name) + "\"/>\n";
    xml += "  </Collection>\n</VTKFile>\n";
    write_atomically(pvd, [&](const fs::path& tmp) {
        std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
        f.write(xml.data(), static_cast<std::streamsize>(xml.size()));
        f.close();
        if (!f)
            fail(pvd, "cannot write " + tmp.string());
    });
    s.finished = true;
    return pvd;
}

std::size_t PvdSeriesWriter::frame_count() const { return m_impl->frames.size(); }

fs::path PvdSeriesWriter::pvd_path() const { return m_impl->dir / (m_impl->basename + ".pvd"); }

}  // namespace stab::mesh
