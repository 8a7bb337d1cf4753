// SPDX-License-Identifier: MIT
#pragma once
/// The byte layout of a `.stab` file, the one place the writer (write.cpp) and the loader
/// (read.cpp) take it from: the header's constants and field offsets, the section table's entry
/// fields, the sections (id, name, scalar type, required) and which Model array each holds, and
/// the byte helpers. docs/cache-format.md describes the same layout for readers of the bytes;
/// a change here is a change there and a bump of format_version.

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/cache/cache.hpp"

namespace stab::cache::detail {

// ---------------------------------------------------------------------------------------------
// Layout constants (docs/cache-format.md).

inline constexpr std::array<unsigned char, 8> magic_bytes = {0x89, 'S', 'T', 'A', 'B', 0x0D, 0x0A, 0x1A};
inline constexpr std::uint32_t endian_marker = 0x01020304u;
inline constexpr std::uint32_t endian_marker_swapped = 0x04030201u;
inline constexpr std::uint16_t scalar_size = sizeof(double);
inline constexpr std::uint16_t index_size = sizeof(std::int32_t);
inline constexpr std::uint64_t header_size = 160;
inline constexpr std::uint64_t entry_size = 48;
inline constexpr std::uint64_t alignment = 64;
inline constexpr std::uint64_t max_sections = 1024;

// Header field offsets.
inline constexpr std::size_t off_magic = 0;
inline constexpr std::size_t off_version = 8;
inline constexpr std::size_t off_endian = 12;
inline constexpr std::size_t off_scalar_size = 16;
inline constexpr std::size_t off_index_size = 18;
inline constexpr std::size_t off_header_size = 20;
inline constexpr std::size_t off_section_count = 24;
inline constexpr std::size_t off_entry_size = 28;
inline constexpr std::size_t off_file_size = 32;
inline constexpr std::size_t off_node_count = 40;
inline constexpr std::size_t off_tet_count = 48;
inline constexpr std::size_t off_info = 56;  // 8 × binary64
inline constexpr std::size_t off_mesh_hash = 120;
inline constexpr std::size_t off_settings_hash = 128;
inline constexpr std::size_t off_treatment = 136;         // u8, Treatment
inline constexpr std::size_t off_selection = 137;         // u8, Selection
inline constexpr std::size_t off_reserved = 138;          // 6 zero bytes
inline constexpr std::size_t off_certified_lambda = 144;  // binary64
inline constexpr std::size_t off_header_checksum = 152;

// Section table entry field offsets.
inline constexpr std::size_t ent_id = 0;
inline constexpr std::size_t ent_type = 4;
inline constexpr std::size_t ent_flags = 5;
inline constexpr std::size_t ent_reserved0 = 6;  // u16
inline constexpr std::size_t ent_count = 8;
inline constexpr std::size_t ent_offset = 16;
inline constexpr std::size_t ent_byte_size = 24;
inline constexpr std::size_t ent_checksum = 32;
inline constexpr std::size_t ent_reserved1 = 40;  // u64

inline constexpr std::uint8_t flag_optional = 1;

enum class ScalarType : std::uint8_t { f64 = 1, i32 = 2, u8 = 3 };

constexpr std::uint64_t scalar_bytes(ScalarType t) {
    switch (t) {
        case ScalarType::f64:
            return 8;
        case ScalarType::i32:
            return 4;
        case ScalarType::u8:
            return 1;
    }
    return 0;
}

template <class T>
constexpr ScalarType scalar_type_of() {
    if constexpr (std::is_same_v<T, double>)
        return ScalarType::f64;
    else if constexpr (std::is_same_v<T, std::int32_t>)
        return ScalarType::i32;
    else {
        static_assert(std::is_same_v<T, std::uint8_t>);
        return ScalarType::u8;
    }
}

enum SectionId : std::uint32_t {
    sec_rest_positions = 1,
    sec_tets = 2,
    sec_node_mass = 3,
    sec_shape_class = 4,
    sec_omega2 = 5,
    sec_filtered_modes = 6,
    sec_constraint_kind = 7,
    sec_filtered = 8,
    sec_filtered_stiffness = 9,
    sec_edge_nodes = 10,
    sec_edge_rest = 11,
    sec_height_nodes = 12,
    sec_height_rest = 13,
    sec_volume_nodes = 14,
    sec_volume_rest = 15,
    sec_fixed = 16,
    sec_modal_element = 17,
    sec_modal_vectors = 18,
    sec_added_mass = 19,
};
inline constexpr std::uint32_t section_id_count = 19;

struct SectionSpec {
    std::uint32_t id;
    const char* name;
    ScalarType type;
    bool required;
};

inline constexpr std::array<SectionSpec, section_id_count> section_specs = {{
    {sec_rest_positions, "rest_positions", ScalarType::f64, true},
    {sec_tets, "tets", ScalarType::i32, true},
    {sec_node_mass, "node_mass", ScalarType::f64, true},
    {sec_shape_class, "shape_class", ScalarType::u8, true},
    {sec_omega2, "omega2", ScalarType::f64, true},
    {sec_filtered_modes, "filtered_modes", ScalarType::u8, true},
    {sec_constraint_kind, "constraint_kind", ScalarType::u8, true},
    {sec_filtered, "filtered", ScalarType::i32, false},
    {sec_filtered_stiffness, "filtered_stiffness", ScalarType::f64, false},
    {sec_edge_nodes, "edge_nodes", ScalarType::i32, false},
    {sec_edge_rest, "edge_rest", ScalarType::f64, false},
    {sec_height_nodes, "height_nodes", ScalarType::i32, false},
    {sec_height_rest, "height_rest", ScalarType::f64, false},
    {sec_volume_nodes, "volume_nodes", ScalarType::i32, false},
    {sec_volume_rest, "volume_rest", ScalarType::f64, false},
    {sec_fixed, "fixed", ScalarType::u8, false},
    {sec_modal_element, "modal_element", ScalarType::i32, false},
    {sec_modal_vectors, "modal_vectors", ScalarType::f64, false},
    {sec_added_mass, "added_mass", ScalarType::f64, false},
}};

inline const SectionSpec* find_spec(std::uint32_t id) {
    return id >= 1 && id <= section_id_count ? &section_specs[id - 1] : nullptr;
}

/// The section id of a Model array's name (check_model() names the array); 0 for none.
inline std::uint32_t section_of(std::string_view array) {
    for (const SectionSpec& s : section_specs)
        if (array == s.name)
            return s.id;
    return 0;
}

inline const char* section_name(std::uint32_t id) {
    const SectionSpec* s = find_spec(id);
    return s ? s->name : "unknown";
}

/// Calls f(id, vector) for every array of the model, in section id order.
template <class M, class F>
void visit_sections(M& m, F&& f) {
    f(sec_rest_positions, m.rest_positions);
    f(sec_tets, m.tets);
    f(sec_node_mass, m.node_mass);
    f(sec_shape_class, m.shape_class);
    f(sec_omega2, m.omega2);
    f(sec_filtered_modes, m.filtered_modes);
    f(sec_constraint_kind, m.constraint_kind);
    f(sec_filtered, m.filtered);
    f(sec_filtered_stiffness, m.filtered_stiffness);
    f(sec_edge_nodes, m.edge_nodes);
    f(sec_edge_rest, m.edge_rest);
    f(sec_height_nodes, m.height_nodes);
    f(sec_height_rest, m.height_rest);
    f(sec_volume_nodes, m.volume_nodes);
    f(sec_volume_rest, m.volume_rest);
    f(sec_fixed, m.fixed);
    f(sec_modal_element, m.modal_element);
    f(sec_modal_vectors, m.modal_vectors);
    f(sec_added_mass, m.added_mass);
}

/// The bake settings of the header, in stored order.
inline std::array<double, 8> info_values(const BakeInfo& i) {
    return {i.material.young_modulus, i.material.poisson_ratio,
            i.material.density,       i.dt,
            i.stability_radius,       i.safety,
            i.omega2_limit,           i.typical_edge};
}

inline void set_info_values(BakeInfo& i, const std::array<double, 8>& v) {
    i.material.young_modulus = v[0];
    i.material.poisson_ratio = v[1];
    i.material.density = v[2];
    i.dt = v[3];
    i.stability_radius = v[4];
    i.safety = v[5];
    i.omega2_limit = v[6];
    i.typical_edge = v[7];
}

// ---------------------------------------------------------------------------------------------
// Byte helpers (native byte order; the endianness marker records it).

template <class T>
void put(std::byte* buf, std::size_t off, T v) {
    std::memcpy(buf + off, &v, sizeof(T));
}

template <class T>
T get(const std::byte* buf, std::size_t off) {
    T v;
    std::memcpy(&v, buf + off, sizeof(T));
    return v;
}

constexpr std::uint64_t align_up(std::uint64_t x) { return (x + alignment - 1) / alignment * alignment; }

inline std::uint64_t xxh64(const void* data, std::size_t n) { return XXH64(data, n, 0); }

inline std::string hex(std::uint64_t v) {
    char buf[19];
    std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
    return buf;
}

/// errno as text, for messages.
inline std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

}  // namespace stab::cache::detail
