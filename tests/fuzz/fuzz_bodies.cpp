// SPDX-License-Identifier: MIT
#include "fuzz_bodies.hpp"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"

namespace stab::fuzz {

namespace fs = std::filesystem;

namespace {

// ---------------------------------------------------------------------------------------------
// .stab loader. Each input is loaded as it is, and again with its checksums recomputed
// (docs/cache-format.md) so that mutations reach the section table and the consistency
// checks, which random bytes almost never do past the checksums.

template <class T>
T get(const std::vector<std::byte>& b, std::size_t off) {
    T v;
    std::memcpy(&v, b.data() + off, sizeof(T));
    return v;
}

template <class T>
void put(std::vector<std::byte>& b, std::size_t off, T v) {
    std::memcpy(b.data() + off, &v, sizeof(T));
}

bool load_consistent(std::span<const std::byte> bytes) {
    const auto r = cache::read_bytes(bytes);
    return r.ok() || !r.error().message.empty();
}

bool cache_one(const std::uint8_t* data, std::size_t size) {
    std::vector<std::byte> b(size);
    if (size)
        std::memcpy(b.data(), data, size);
    if (!load_consistent(b))
        return false;
    constexpr std::size_t header = 160, entry = 48;  // header size, section-table entry size
    if (size < header)
        return true;
    const auto n = get<std::uint32_t>(b, 24);
    std::size_t i = 0;
    for (; i < n && header + (i + 1) * entry <= size; ++i) {
        const std::size_t at = header + i * entry;
        const auto off = get<std::uint64_t>(b, at + 16), bytes = get<std::uint64_t>(b, at + 24);
        if (off <= size && bytes <= size - off)
            put<std::uint64_t>(b, at + 32, XXH64(b.data() + off, bytes, 0));
    }
    XXH64_state_t s;
    XXH64_reset(&s, 0);
    XXH64_update(&s, b.data(), 152);
    XXH64_update(&s, b.data() + header, i * entry);
    put<std::uint64_t>(b, 152, XXH64_digest(&s));
    return load_consistent(b);
}

// ---------------------------------------------------------------------------------------------
// Mesh readers: the input is written to a file with the reader's extension and read as
// stab-prep reads it (read_mesh, then validate). Every read either succeeds with indices in
// range or throws stab::Exception whose message starts with the file name.

/// A folder of this process for the input files, removed at exit.
const fs::path& scratch() {
    static const fs::path dir = [] {
        // A fixed-width name: the messages hold the path, and a path whose length changed from
        // run to run would change the code paths taken, and so what a fixed seed explores.
        std::string pid = std::to_string(::getpid());
        pid.insert(0, 10 - std::min<std::size_t>(10, pid.size()), '0');
        fs::path d = fs::temp_directory_path() / ("stab_fuzz_" + pid);
        fs::create_directories(d);
        return d;
    }();
    static const struct Cleanup {
        ~Cleanup() {
            std::error_code ec;
            fs::remove_all(dir, ec);
        }
    } cleanup;
    return dir;
}

void write(const fs::path& file, const char* data, std::size_t size) {
    std::error_code ec;
    fs::remove(file, ec);
    std::ofstream(file, std::ios::binary).write(data, static_cast<std::streamsize>(size));
}

/// `also`: another file whose name a message may start with (the other file of a TetGen pair,
/// which is where the problem may be).
bool read_as(const fs::path& file, const fs::path& also = {}) {
    try {
        TetMesh mesh = mesh::read_mesh(file);
        for (const auto& t : mesh.tets)
            for (const auto v : t)
                if (v < 0 || static_cast<std::size_t>(v) >= mesh.points.size())
                    return false;
        if (!mesh.fixed.empty() && mesh.fixed.size() != mesh.points.size())
            return false;
        bake::validate(mesh);
        if (mesh.points.empty() || mesh.tets.empty())
            return false;  // an empty mesh must be refused
    } catch (const Exception& e) {
        const std::string_view what(e.what());
        return what.rfind(file.string(), 0) == 0 || (!also.empty() && what.rfind(also.string(), 0) == 0);
    } catch (...) {
        return false;
    }
    return true;
}

/// TetGen reads a pair: the input up to a line "#ele" is the .node file, the rest the .ele
/// file (no such line: all of it is the .node file, beside a fixed one-tet .ele).
bool tetgen_one(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const auto split = text.find("\n#ele\n");
    const fs::path node = scratch() / "f.node", ele = scratch() / "f.ele";
    if (split == std::string_view::npos) {
        write(node, text.data(), text.size());
        const std::string one = "1 4 0\n1 1 2 3 4\n";
        write(ele, one.data(), one.size());
    } else {
        write(node, text.data(), split + 1);
        write(ele, text.data() + split + 6, text.size() - split - 6);
    }
    // Either name reads the pair; a message names whichever of the two files is wrong.
    return size % 2 ? read_as(ele, node) : read_as(node, ele);
}

bool mesh_one(Target t, const std::uint8_t* data, std::size_t size) {
    if (t == Target::tetgen)
        return tetgen_one(data, size);
    const fs::path file =
        scratch() / ("f." + std::string(target_name(t) == "medit" ? "mesh" : target_name(t)));
    write(file, reinterpret_cast<const char*>(data), size);
    return read_as(file);
}

}  // namespace

std::string_view target_name(Target t) noexcept {
    switch (t) {
        case Target::cache:
            return "cache";
        case Target::msh:
            return "msh";
        case Target::tetgen:
            return "tetgen";
        case Target::medit:
            return "medit";
        case Target::vtu:
            return "vtu";
        case Target::vtk:
            return "vtk";
    }
    return "unknown";
}

bool run_one(Target t, const std::uint8_t* data, std::size_t size) {
    return t == Target::cache ? cache_one(data, size) : mesh_one(t, data, size);
}

}  // namespace stab::fuzz
