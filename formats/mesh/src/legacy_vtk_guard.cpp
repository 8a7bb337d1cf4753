// SPDX-License-Identifier: MIT
// The guard of legacy .vtk input: a walk of the whole file as vtkDataReader 9.1 reads it,
// before VTK reads it (vtk_guards.hpp says why there is a guard at all). The reading layer,
// words and values as VTK's streams read them, is LegacyLexer (legacy_vtk_lexer.hpp); this
// file is the grammar, in named passes: the header, the dataset's sections (FIELD, POINTS,
// CELLS, CELL_TYPES), then the attributes (POINT_DATA, CELL_DATA), with one walk of an array's
// values that every section uses.

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <vtkInformationDoubleKey.h>
#include <vtkInformationDoubleVectorKey.h>
#include <vtkInformationIdTypeKey.h>
#include <vtkInformationIntegerKey.h>
#include <vtkInformationIntegerVectorKey.h>
#include <vtkInformationKeyLookup.h>
#include <vtkInformationStringKey.h>
#include <vtkInformationStringVectorKey.h>
#include <vtkInformationUnsignedLongKey.h>

#include "legacy_vtk_lexer.hpp"
#include "text_reader.hpp"
#include "vtk_guards.hpp"

namespace stab::mesh::detail {

namespace {

/// Refuse POINTS / CELLS counts of a legacy file that its size cannot hold (no compression
/// there: a point takes at least 6 bytes as text, a cell list entry at least 2).
void check_legacy_counts(const std::filesystem::path& file) {
    const std::string head = head_of(file, header_scan_bytes);
    const auto size = static_cast<double>(std::filesystem::file_size(file));
    if (const auto points = number_after(head, "\nPOINTS ")) {
        if (*points < 0)
            fail(file, "malformed or negative POINTS count");
        if (6.0 * double(*points) > size)
            fail(file, "POINTS " + std::to_string(*points) + " is more than a file of " +
                           std::to_string(std::int64_t(size)) + " bytes can hold (truncated or corrupt?)");
    }
    if (const auto at = head.find("\nCELLS "); at != std::string::npos) {
        std::string_view rest = std::string_view(head).substr(at + 7);
        const auto cells = number_after(rest, "");
        rest = rest.substr(std::min(rest.size(), rest.find_first_of(" \t", rest.find_first_not_of(" \t"))));
        const auto ids = number_after(rest, "");
        if (!cells || !ids || *cells < 0 || *ids < 0)
            fail(file, "malformed or negative CELLS counts");
        if (2.0 * double(*ids) > size)
            fail(file, "CELLS " + std::to_string(*cells) + " " + std::to_string(*ids) +
                           " is more than a file of " + std::to_string(std::int64_t(size)) +
                           " bytes can hold (truncated or corrupt?)");
    }
}

/// Walk a legacy file as vtkDataReader 9.1 reads it and bound, before VTK sees them, every count
/// it allocates or loops from: FIELD array counts, each array's tuples x components, the
/// length prefix of each binary string, CELLS / CELL_TYPES / LOOKUP_TABLE sizes, the lengths of
/// vector INFORMATION keys. Each is checked against the bytes left in the file from where its
/// data starts (binary: the exact byte count; ASCII: a value takes at least 2 bytes, a string a
/// line), and ASCII arrays must hold as many values as they declare. It refuses whatever it does
/// not read as VTK would, rather than leave it to VTK: an unknown keyword or type, a malformed
/// count or value, a read that would fail (each such failure has made VTK 9.1 read the rest of
/// the file out of step, and dereference a null FIELD or walk past a buffer: fuzz_vtk). Where VTK
/// compares what it read as a C string, so does the walk (a NUL byte ends a keyword or a line).
/// The only parts it reads leniently, as VTK does, are unknown lines and keys in METADATA blocks.
class LegacyWalk : private LegacyLexer {
public:
    LegacyWalk(const std::filesystem::path& file, std::string_view text) : LegacyLexer(file, text) {}

    /// The passes in file order: the header, then the dataset's sections, which end at the
    /// first POINT_DATA or CELL_DATA, where the attributes run to the end of the file.
    void run() {
        if (header())
            sections();
    }

private:
    /// vtkDataReader::ReadHeader, then the DATASET line. False where VTK stops reading (its own
    /// error, which the adapter reports): nothing after it needs a guard then.
    bool header() {
        // Two lines (version, title), then the file type, a word.
        std::string_view first;
        if (!line(first) || !skip_line())
            return false;
        const std::string format = lower(token());
        // vtkDataReader::ReadHeader: "%d.%d" after the 22-byte prefix, both or the version is
        // 0 (so "Version 5" without a minor number reads the old CELLS layout, found by fuzz_vtk).
        const std::string_view prefix = "# vtk DataFile Version";
        if (first.rfind(prefix, 0) == 0) {
            const std::string rest(first.substr(prefix.size(), 255 - prefix.size()));
            int major = 0, minor = 0;
            if (std::sscanf(rest.c_str(), "%d.%d", &major, &minor) != 2)
                major = 0;
            m_new_cells = major >= 5;
        }
        m_binary = format.rfind("binary", 0) == 0;
        if (!m_binary && format.rfind("ascii", 0) != 0)
            return false;  // VTK: "Unrecognized file type"
        if (lower(token()).rfind("dataset", 0) != 0)
            return false;  // checked by the caller, as
        token();           // UNSTRUCTURED_GRID is
        return true;
    }

    /// The dataset's sections, in any order, until the attributes begin or the file ends.
    void sections() {
        while (true) {
            const std::size_t at = skip_space();
            const std::string_view key_text = token();
            const std::string key = lower(key_text);
            if (key.empty()) {
                if (m_pos < m_text.size())
                    fail_here(at, "a keyword that begins with a NUL byte (corrupt file?)");
                return;
            }
            if (key.rfind("field", 0) == 0) {
                field(at);
            } else if (key.rfind("points", 0) == 0) {
                const std::int64_t n = count(at, "POINTS");
                array(at, "POINTS", std::string(token()), n, 3);
            } else if (key.rfind("cells", 0) == 0) {
                cells(at);
            } else if (key.rfind("cell_types", 0) == 0) {
                const std::int64_t n = count(at, "CELL_TYPES");
                array(at, "CELL_TYPES", "int", n, 1, false);
                check_types(at, last_values());
                types_read(at, n);
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                attributes(at, key.rfind("cell_data", 0) == 0);
                return;
            } else {
                fail_here(at, "unknown keyword " + printable(key_text) +
                                  " (an UNSTRUCTURED_GRID has FIELD, POINTS, CELLS, CELL_TYPES, POINT_DATA, "
                                  "CELL_DATA)");
            }
        }
    }

    /// vtkDataReader::ReadArray(type, tuples, components), then the METADATA block after it.
    void array(std::size_t at, const std::string& where, const std::string& type_text, std::int64_t tuples,
               std::int64_t components, bool with_metadata = true) {
        const std::string type = lower(type_text);
        if (tuples < 0 || components < 0)
            fail_here(at, where + ": negative size (" + std::to_string(tuples) + " tuples of " +
                              std::to_string(components) + " components)");
        if (components == 0 && tuples > 0)
            fail_here(at, where + ": " + std::to_string(tuples) + " tuples of no components");
        const long double values = static_cast<long double>(tuples) * static_cast<long double>(components);
        const bool plain = std::all_of(type.begin(), type.end(), [](char c) {
            return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
        });
        const std::string count = std::to_string(tuples) + " x " + std::to_string(components) + " " +
                                  (plain ? type : printable(type_text)) + " values";
        const ArrayType t = array_type(at, where, type, type_text);
        m_data = {};
        if (t.strings && m_binary)
            binary_strings(at, where, count, values);
        else if (t.strings)
            ascii_strings(at, where, count, values);
        else if (m_binary && !t.variants)
            binary_values(at, where, count, values, t, type);
        else
            ascii_values(at, where, count, values, t.variants, type);
        if (with_metadata)
            metadata(at, where, components);
    }

    /// How a type's values are laid out: binary bytes per value, or bits, strings, variants.
    struct ArrayType {
        std::uint64_t bytes = 0;  ///< binary: bytes per value; 0: bits, strings, variants
        bool bits = false, strings = false, variants = false;
    };
    ArrayType array_type(std::size_t at, const std::string& where, const std::string& type,
                         const std::string& type_text) const {
        ArrayType t;
        if (type.rfind("bit", 0) == 0)
            t.bits = true;
        else if (type == "char" || type == "signed_char" || type.rfind("unsigned_char", 0) == 0)
            t.bytes = 1;
        else if (type.rfind("short", 0) == 0 || type.rfind("unsigned_short", 0) == 0)
            t.bytes = 2;
        else if (type.rfind("vtkidtype", 0) == 0 || type.rfind("int", 0) == 0 ||
                 type.rfind("unsigned_int", 0) == 0)
            t.bytes = 4;
        else if (type.rfind("long", 0) == 0 || type.rfind("unsigned_long", 0) == 0 ||
                 type.rfind("vtktypeint64", 0) == 0 || type.rfind("vtktypeuint64", 0) == 0)
            t.bytes = 8;
        else if (type.rfind("float", 0) == 0)
            t.bytes = 4;
        else if (type.rfind("double", 0) == 0)
            t.bytes = 8;
        else if (type.rfind("string", 0) == 0 || type.rfind("utf8_string", 0) == 0)
            t.strings = true;
        else if (type.rfind("variant", 0) == 0)
            t.variants = true;
        else
            unsupported(at, where, type_text);  // VTK: "Unsupported data type"
        return t;
    }

    /// Binary strings: a length prefix each (its top two bits say how long the prefix is).
    void binary_strings(std::size_t at, const std::string& where, const std::string& count,
                        long double values) {
        skip_line();
        if (values > static_cast<long double>(left()))
            too_big(at, where, count, values);
        for (std::int64_t k = 0; k < static_cast<std::int64_t>(values); ++k) {
            if (left() < 1)
                too_big(at, where, "string " + std::to_string(k + 1) + " of " + count, 1);
            const auto first = static_cast<unsigned char>(m_text[m_pos]);
            const std::size_t header = (first >> 6) == 3   ? 1
                                       : (first >> 6) == 2 ? 2
                                       : (first >> 6) == 1 ? 4
                                                           : 8;
            if (left() < header)
                too_big(at, where, "the length of string " + std::to_string(k + 1) + " of " + count, header);
            std::uint64_t length = 0;
            for (std::size_t b = 0; b < header; ++b)
                length = length << 8 | static_cast<unsigned char>(m_text[m_pos + b]);
            if (header < 8)
                length &= (std::uint64_t{1} << (8 * header - 2)) - 1;
            m_pos += header;
            if (length > left())
                fail_here(at, where + ": string " + std::to_string(k + 1) + " of " + count + " declares " +
                                  std::to_string(length) + " bytes, more than the " + std::to_string(left()) +
                                  " bytes left in the file (truncated or corrupt file?)");
            m_pos += static_cast<std::size_t>(length);
        }
    }

    /// ASCII strings: a line each.
    void ascii_strings(std::size_t at, const std::string& where, const std::string& count,
                       long double values) {
        skip_line();
        const auto lines = static_cast<long double>(
            std::count(m_text.begin() + static_cast<std::ptrdiff_t>(m_pos), m_text.end(), '\n') + 1);
        if (values > lines)
            fail_here(at, where + ": " + count + " need a line each, more than the " +
                              std::to_string(static_cast<std::int64_t>(lines)) +
                              " lines left in the file (truncated or corrupt file?)");
        for (std::int64_t k = 0; k < static_cast<std::int64_t>(values); ++k) {
            const std::size_t line_at = m_pos;
            const std::size_t eol = std::min(m_text.find('\n', m_pos), m_text.size());
            decodable(line_at, where + ": string " + std::to_string(k + 1) + " of " + count,
                      m_text.substr(m_pos, eol - m_pos));
            skip_line();
        }
    }

    /// Binary numbers (or bits): exactly the bytes they need.
    void binary_values(std::size_t at, const std::string& where, const std::string& count, long double values,
                       const ArrayType& t, const std::string& type) {
        if (values > 0) {
            skip_line();
            const long double need =
                t.bits ? std::ceil(values / 8) : values * static_cast<long double>(t.bytes);
            if (need > static_cast<long double>(left()))
                too_big(at, where, count, need);
            if (!t.bits)
                m_data = {m_pos, static_cast<std::int64_t>(values), t.bytes,
                          type.find("unsigned") == 0 || type.find("vtktypeuint") == 0};
            m_pos += static_cast<std::size_t>(need);
        }
    }

    /// ASCII numbers (or variants, "type value" pairs): each word read as VTK reads it.
    void ascii_values(std::size_t at, const std::string& where, const std::string& count, long double values,
                      bool variants, const std::string& type) {
        const long double tokens = variants ? 2 * values : values;
        if (tokens > static_cast<long double>(left() + 1) / 2)
            too_big(at, where, count, 2 * tokens - 1);
        m_data = {m_pos, static_cast<std::int64_t>(variants ? 0 : values), 0, false};
        // Each value must be a whole number of its type: VTK's stream would read a prefix
        // ("1field00" as 1), and its Peek then clears the failure, so that the rest of the
        // token is read as the next keyword (a "field..." there made VTK 9.1 dereference a
        // null FIELD: fuzz_vtk).
        // A variant is "type value": an int, then a std::string (a whole word, any length).
        const Value kind = variants ? Value::int32 : value_kind(type);
        for (std::int64_t k = 0; k < static_cast<std::int64_t>(tokens); ++k) {
            const bool variant_text = variants && k % 2 == 1;
            const std::string_view value = variant_text ? word() : raw_token();
            if (variant_text)
                decodable(at, where + ": value " + std::to_string(k / 2 + 1) + " of " + count, value);
            if (value.empty())
                fail_here(at, where + ": the file ends after " + std::to_string(k) + " of the " +
                                  std::to_string(static_cast<std::int64_t>(tokens)) + " values of " + count +
                                  " (truncated file or wrong count)");
            if (!variant_text && !is_number(value, kind))
                fail_here(at, where + ": value " + std::to_string(k + 1) + " of " + count + ", " +
                                  printable(value) + ", is not " + kind_name(kind) + " (corrupt file?)");
        }
    }

    /// The blank lines and the optional METADATA block after an array (ReadArray's tail).
    void metadata(std::size_t at, const std::string& where, std::int64_t components) {
        // VTK peeks 256 bytes and pops the line at each '\n' among leading ' ' and '\r'; 256 of
        // them with no line end make its loop peek the same bytes forever.
        while (true) {
            std::size_t p = m_pos;
            while (p < m_text.size() && (m_text[p] == ' ' || m_text[p] == '\r'))
                ++p;
            if (p - m_pos >= 256)
                fail_here(m_pos, where +
                                     ": 256 or more blanks without a line end after the values "
                                     "(VTK 9.1's reader loops forever on them; corrupt file?)");
            if (p < m_text.size() && m_text[p] == '\n') {
                m_pos = p + 1;
                continue;
            }
            break;
        }
        if (left() < 8 || lower(m_text.substr(m_pos, 8)) != "metadata")
            return;
        skip_line();
        std::string_view l;
        while (line(l)) {
            const std::string low = lower(l);
            if (low.empty())
                break;  // a blank line (or one that starts with NUL) ends the block
            if (low.rfind("component_names", 0) == 0) {
                for (std::int64_t i = 0; i < components; ++i) {
                    const std::size_t name_at = m_pos;
                    std::string_view component;
                    if (!line(component))
                        fail_here(at, where + ": METADATA: the file ends after " + std::to_string(i) +
                                          " of the " + std::to_string(components) +
                                          " COMPONENT_NAMES (truncated file?)");
                    decodable(name_at, where + ": METADATA: component name " + std::to_string(i + 1),
                              component);
                }
                continue;
            }
            int keys = 0;
            if (low.rfind("information", 0) == 0 && std::sscanf(low.c_str(), "information %d", &keys) == 1)
                information(at, where, keys);
        }
    }

    /// One value that VTK reads with operator>> into `kind`: refused unless the whole word is one
    /// (a failed read leaves VTK's stream failing, and the rest of the file read out of step).
    void value(std::size_t at, const std::string& where, Value kind) {
        const std::string_view v = raw_token();
        if (!is_number(v, kind))
            fail_here(at, where + ": " +
                              (v.empty() ? std::string("the file ends")
                                         : printable(v) + " is not " + kind_name(kind)) +
                              " where VTK reads " + kind_name(kind) + " (corrupt file?)");
    }

    /// vtkDataReader::ReadInformation: the key classes say how each DATA block is laid out. A
    /// line or key VTK does not know it skips with a warning, and so does this walk; a read that
    /// would fail is refused.
    void information(std::size_t block_at, const std::string& where, int keys) {
        for (int k = 0; k < keys; ++k) {
            std::string_view l;
            std::size_t at = m_pos;
            do {
                at = m_pos;
                if (!line(l))
                    fail_here(block_at, where + ": METADATA: the file ends after " + std::to_string(k) +
                                            " of the " + std::to_string(keys) +
                                            " INFORMATION keys (truncated file?)");
            } while (l.empty());
            if (l.rfind("NAME ", 0) != 0)
                continue;
            char name[256] = {}, location[256] = {};
            const std::string text(l);
            if (std::sscanf(text.c_str(), "NAME %255s LOCATION %255s", name, location) != 2)
                continue;
            vtkInformationKey* key = vtkInformationKeyLookup::Find(name, location);
            if (!key)
                continue;
            const std::string key_where = where + ": INFORMATION key " + name;
            if (vtkInformationStringKey::SafeDownCast(key)) {
                std::string_view data;  // "DATA value"
                if (line(data)) {
                    char value[256] = {};
                    const std::string data_line(data);
                    if (std::sscanf(data_line.c_str(), "DATA %255s", value) == 1)
                        decodable(at, key_where, value);
                }
                continue;
            }
            const bool doubles = vtkInformationDoubleVectorKey::SafeDownCast(key) != nullptr;
            const bool ints = vtkInformationIntegerVectorKey::SafeDownCast(key) != nullptr;
            const bool strings = vtkInformationStringVectorKey::SafeDownCast(key) != nullptr;
            Value scalar = Value::int32;
            if (vtkInformationDoubleKey::SafeDownCast(key))
                scalar = Value::float64;
            else if (vtkInformationIdTypeKey::SafeDownCast(key))
                scalar = Value::int64;
            else if (vtkInformationUnsignedLongKey::SafeDownCast(key))
                scalar = Value::uint64;
            else if (!vtkInformationIntegerKey::SafeDownCast(key) && !doubles && !ints && !strings)
                continue;
            if (token().rfind("DATA", 0) != 0)
                continue;  // VTK: "Malformed data block", key skipped
            if (!doubles && !ints && !strings) {
                value(at, key_where, scalar);
                skip_line();
                continue;
            }
            std::int64_t length = 0;
            if (!integer(length) || length > std::numeric_limits<int>::max())
                fail_here(at, key_where + ": malformed length (corrupt file?)");
            if (length < 0)
                fail_here(at, key_where + ": negative length " + std::to_string(length));
            if (strings) {
                skip_line();
                for (std::int64_t i = 0; i < length; ++i) {
                    std::string_view entry;
                    if (!line(entry))
                        fail_here(at, key_where + ": the file ends after " + std::to_string(i) + " of its " +
                                          std::to_string(length) + " strings (truncated file?)");
                    decodable(at, key_where, entry);
                }
                continue;
            }
            if (length == 0)
                continue;
            if (static_cast<long double>(length) > static_cast<long double>(left() + 1) / 2)
                too_big(at, key_where, std::to_string(length) + " values", 2.0L * length - 1);
            for (std::int64_t i = 0; i < length; ++i)
                value(at, key_where, doubles ? Value::float64 : Value::int32);
            skip_line();
        }
    }

    /// FIELD name numArrays, then each array: name components tuples type data (or NULL_ARRAY).
    /// Anything VTK cannot read here is refused, not left to VTK: vtkUnstructuredGridReader 9.1
    /// dereferences the null field data that ReadFieldData then returns (found by fuzz_vtk).
    void field(std::size_t at) {
        const std::string name(token());
        std::int64_t arrays = 0;
        const std::string where = "FIELD " + printable(name);
        if (name.empty() || !integer(arrays))
            fail_here(at, where + ": malformed header (expected FIELD <name> <number of arrays>)");
        if (arrays < 0)
            fail_here(at, where + ": negative number of arrays " + std::to_string(arrays));
        // Each array takes at least a NULL_ARRAY line; VTK allocates a table of them first.
        if (static_cast<long double>(arrays) * 11 > static_cast<long double>(left()) + 11)
            too_big(at, where, std::to_string(arrays) + " arrays", 11.0L * arrays);
        for (std::int64_t i = 0; i < arrays; ++i) {
            const std::size_t array_at = skip_space();
            const std::string_view array_name = token();
            if (array_name.empty())
                fail_here(array_at,
                          where + ": " +
                              (m_pos < m_text.size() ? "array " + std::to_string(i + 1) + " has no name"
                                                     : "the file ends after " + std::to_string(i) +
                                                           " of its " + std::to_string(arrays) + " arrays") +
                              " (truncated or corrupt file, or wrong count)");
            if (array_name == "NULL_ARRAY")
                continue;
            const std::string array_where = where + " array " + printable(array_name);
            decodable(array_at, array_where + ": the name", array_name);
            std::int64_t components = 0, tuples = 0;
            if (!integer(components) || !integer(tuples) || components > std::numeric_limits<int>::max())
                fail_here(array_at,
                          array_where + ": malformed header (expected <name> <components> <tuples> <type>)");
            const std::string type(token());
            array(array_at, array_where, type, tuples, components);
        }
    }

    void cells(std::size_t at) {
        const std::int64_t first = count(at, "CELLS");
        const std::int64_t second = count(at, "CELLS");
        if (m_new_cells) {    // CELLS offsets connectivity, OFFSETS type data, CONNECTIVITY type data
            if (first < 1) {  // VTK: an empty cell array, and nothing more read
                cells_read(at, 0);
                return;
            }
            const std::size_t offsets_at = skip_space();
            if (lower(token()) != "offsets")
                fail_here(offsets_at, "CELLS: expected OFFSETS (corrupt file?)");
            array(at, "CELLS offsets", std::string(token()), first, 1);
            const std::vector<std::int64_t> offsets = last_values();
            const std::size_t connectivity_at = skip_space();
            if (lower(token()) != "connectivity")
                fail_here(connectivity_at, "CELLS: expected CONNECTIVITY (corrupt file?)");
            array(connectivity_at, "CELLS connectivity", std::string(token()), second, 1);
            check_offsets(at, offsets, second);
            cells_read(at, first - 1);
            return;
        }
        if (first < 0 || second < 0)
            fail_here(at, "CELLS: negative counts");
        if (first > second)
            fail_here(at, "CELLS " + std::to_string(first) + " " + std::to_string(second) +
                              ": more cells than list values (corrupt file?)");
        array(at, "CELLS", "int", second, 1, false);
        cell_list(at, first, second);
        cells_read(at, first);
    }

    /// The integer values of the array just walked (binary: big-endian words; ASCII: the words,
    /// already checked to be whole numbers). A value beyond int64 reads as int64's maximum.
    std::vector<std::int64_t> last_values() const {
        std::vector<std::int64_t> out;
        out.reserve(static_cast<std::size_t>(m_data.count));
        std::size_t pos = m_data.begin;
        for (std::int64_t k = 0; k < m_data.count; ++k) {
            if (m_data.bytes > 0) {
                std::uint64_t u = 0;
                for (std::uint64_t b = 0; b < m_data.bytes; ++b)
                    u = u << 8 | static_cast<unsigned char>(m_text[pos + b]);
                pos += m_data.bytes;
                std::int64_t v = 0;
                if (m_data.is_unsigned || m_data.bytes == 8) {
                    v = m_data.is_unsigned &&
                                u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())
                            ? std::numeric_limits<std::int64_t>::max()
                            : static_cast<std::int64_t>(u);
                } else {  // sign-extend
                    const unsigned shift = static_cast<unsigned>(64 - 8 * m_data.bytes);
                    v = static_cast<std::int64_t>(u << shift) >> shift;
                }
                out.push_back(v);
            } else {
                while (pos < m_text.size() && std::isspace(static_cast<unsigned char>(m_text[pos])))
                    ++pos;
                std::size_t p = pos;
                if (p < m_text.size() && m_text[p] == '+')
                    ++p;
                std::int64_t v = 0;
                const auto [ptr, ec] = std::from_chars(m_text.data() + p, m_text.data() + m_text.size(), v);
                out.push_back(ec == std::errc() ? v : std::numeric_limits<std::int64_t>::max());
                pos = static_cast<std::size_t>(ptr - m_text.data());
                while (pos < m_text.size() && !std::isspace(static_cast<unsigned char>(m_text[pos])))
                    ++pos;
            }
        }
        return out;
    }

    /// vtkUnstructuredGrid::SetCells, called once both CELLS and CELL_TYPES are read, walks the
    /// cells by their offsets where a type says polyhedron: the 5.1 offsets must start at 0, never
    /// decrease and end at the connectivity's size (fuzz_vtk: VTK read far out of bounds).
    void check_offsets(std::size_t at, const std::vector<std::int64_t>& offsets,
                       std::int64_t connectivity) const {
        if (offsets.empty())
            return;
        if (offsets.front() != 0)
            fail_here(at, "CELLS offsets: the first offset is " + std::to_string(offsets.front()) +
                              ", not 0 (corrupt file?)");
        for (std::size_t k = 1; k < offsets.size(); ++k)
            if (offsets[k] < offsets[k - 1])
                fail_here(at, "CELLS offsets: offset " + std::to_string(k) + " (" +
                                  std::to_string(offsets[k]) + ") is less than the one before (" +
                                  std::to_string(offsets[k - 1]) + ") (corrupt file?)");
        if (offsets.back() != connectivity)
            fail_here(at, "CELLS offsets: the last offset is " + std::to_string(offsets.back()) +
                              ", but the connectivity holds " + std::to_string(connectivity) +
                              " values (corrupt file?)");
    }
    /// The types VTK keeps as unsigned char; a polyhedron (42) makes SetCells walk its faces out
    /// of the connectivity, which a tetrahedral mesh has no use for.
    void check_types(std::size_t at, const std::vector<std::int64_t>& types) const {
        for (std::size_t k = 0; k < types.size(); ++k) {
            if (types[k] < 0 || types[k] > 255)
                fail_here(at, "CELL_TYPES: cell " + std::to_string(k) + " has type " +
                                  std::to_string(types[k]) + ", which is no VTK cell type (corrupt file?)");
            if (types[k] == 42)
                fail_here(at, "CELL_TYPES: cell " + std::to_string(k) +
                                  " is a polyhedron (VTK cell type 42), not a tetrahedron");
        }
    }

    /// vtkUnstructuredGrid::SetCells(types, cells), called once both are read, reads one type per
    /// cell from the CELL_TYPES buffer: the counts must agree.
    void cells_read(std::size_t at, std::int64_t n) {
        m_cells = n;
        if (m_types >= 0 && m_types != n)
            fail_here(at, "CELLS: " + std::to_string(n) + " cells, but CELL_TYPES gave " +
                              std::to_string(m_types) + " types (corrupt file?)");
    }
    void types_read(std::size_t at, std::int64_t n) {
        m_types = n;
        if (m_cells >= 0 && m_cells != n)
            fail_here(at, "CELL_TYPES: " + std::to_string(n) + " types, but CELLS gave " +
                              std::to_string(m_cells) + " cells (corrupt file?)");
    }

    /// The legacy CELLS list just walked, "n id...", ncells times in `size` values (its bounds
    /// and, in ASCII, that each value is an integer are checked already). VTK 9.1 trusts it: in
    /// ASCII it reads cell by cell into a buffer of `size` values (a count that overruns it writes
    /// past the buffer), then vtkCellArray::AppendLegacyFormat walks the buffer by the counts
    /// (found by fuzz_vtk: a lower-case "cells" keyword that an earlier, line-based check did not
    /// see). So the counts must be non-negative and use exactly `size` values.
    void cell_list(std::size_t at, std::int64_t ncells, std::int64_t size) const {
        const std::string where = "CELLS " + std::to_string(ncells) + " " + std::to_string(size);
        const std::vector<std::int64_t> values = last_values();
        std::int64_t used = 0;
        for (std::int64_t c = 0; c < ncells; ++c) {
            if (used >= size)
                fail_here(at, where + ": the list ends after " + std::to_string(c) + " of the " +
                                  std::to_string(ncells) + " cells (corrupt file?)");
            const std::int64_t n = values[static_cast<std::size_t>(used)];
            if (n < 0)
                fail_here(at, where + ": cell " + std::to_string(c) + " has a negative point count " +
                                  std::to_string(n) + " (corrupt file?)");
            if (n > size - used - 1)
                fail_here(at, where + ": cell " + std::to_string(c) + " declares " + std::to_string(n) +
                                  " points, more than the " + std::to_string(size - used - 1) +
                                  " values left in the list (corrupt file?)");
            used += 1 + n;
        }
        if (used != size)
            fail_here(at, where + ": the " + std::to_string(ncells) + " cells use " + std::to_string(used) +
                              " of the " + std::to_string(size) + " list values (corrupt file?)");
    }

    /// POINT_DATA / CELL_DATA n, then attributes of n tuples until the end of the file.
    void attributes(std::size_t at, bool cell_data) {
        std::string section = cell_data ? "CELL_DATA" : "POINT_DATA";
        std::int64_t n = count(at, section);
        if (n < 0)
            fail_here(at, section + ": negative count " + std::to_string(n));
        while (true) {
            const std::size_t key_at = skip_space();
            const std::string_view key_text = token();
            const std::string key = lower(key_text);
            if (key.empty()) {
                if (m_pos < m_text.size())
                    fail_here(key_at,
                              section + ": an attribute keyword that begins with a NUL byte (corrupt file?)");
                return;
            }
            const auto named = [&](const std::string& what) {
                const std::string_view name = token();
                const std::string where = section + " " + what + " " + printable(name);
                decodable(key_at, where + ": the name", name);
                return where;
            };
            if (key.rfind("scalars", 0) == 0) {
                const std::string where = named("SCALARS");
                const std::string type(token());
                std::string word = lower(token());
                std::int64_t components = 1;
                if (word != "lookup_table") {
                    components = std::atoi(word.c_str());
                    if (components < 1)
                        fail_here(key_at, where + ": malformed number of components " + printable(word));
                    word = lower(token());
                    if (word != "lookup_table")
                        fail_here(key_at, where + ": expected LOOKUP_TABLE <name>, not " + printable(word));
                }
                if (token().empty() && m_pos >= m_text.size())
                    fail_here(key_at, where + ": the file ends before the LOOKUP_TABLE name");
                array(key_at, where, type, n, components);
            } else if (key.rfind("vectors", 0) == 0 || key.rfind("normals", 0) == 0) {
                const std::string where = named(key.rfind("vectors", 0) == 0 ? "VECTORS" : "NORMALS");
                array(key_at, where, std::string(token()), n, 3);
            } else if (key.rfind("tensors6", 0) == 0) {
                const std::string where = named("TENSORS6");
                array(key_at, where, std::string(token()), n, 6);
            } else if (key.rfind("tensors", 0) == 0) {
                const std::string where = named("TENSORS");
                array(key_at, where, std::string(token()), n, 9);
            } else if (key.rfind("texture_coordinates", 0) == 0) {
                const std::string where = named("TEXTURE_COORDINATES");
                const std::int64_t dim = count(key_at, where);
                if (dim < 1 || dim > 3)
                    fail_here(key_at, where + ": dimension " + std::to_string(dim) + ", not 1, 2 or 3");
                array(key_at, where, std::string(token()), n, dim);
            } else if (key.rfind("global_ids", 0) == 0 || key.rfind("pedigree_ids", 0) == 0 ||
                       key.rfind("edge_flags", 0) == 0) {
                const std::string where = named(key.rfind("global_ids", 0) == 0     ? "GLOBAL_IDS"
                                                : key.rfind("pedigree_ids", 0) == 0 ? "PEDIGREE_IDS"
                                                                                    : "EDGE_FLAGS");
                array(key_at, where, std::string(token()), n, 1);
            } else if (key.rfind("color_scalars", 0) == 0) {
                const std::string where = named("COLOR_SCALARS");
                const std::int64_t components = count(key_at, where);
                array(key_at, where, m_binary ? "unsigned_char" : "float", n, components);
            } else if (key.rfind("lookup_table", 0) == 0) {
                const std::string where =
                    section + " LOOKUP_TABLE " + printable(token());  // a name VTK does not decode
                const std::int64_t size = count(key_at, where);
                if (size < 0)
                    fail_here(key_at, where + ": negative size " + std::to_string(size));
                array(key_at, where, m_binary ? "unsigned_char" : "float", size, 4, false);
            } else if (key.rfind("field", 0) == 0) {
                field(key_at);
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                section = key.rfind("cell_data", 0) == 0 ? "CELL_DATA" : "POINT_DATA";
                n = count(key_at, section);
                if (n < 0)
                    fail_here(key_at, section + ": negative count " + std::to_string(n));
            } else {
                fail_here(
                    key_at,
                    section + ": unknown attribute " + printable(key_text) +
                        " (SCALARS, COLOR_SCALARS, LOOKUP_TABLE, VECTORS, NORMALS, TEXTURE_COORDINATES, "
                        "TENSORS, TENSORS6, GLOBAL_IDS, PEDIGREE_IDS, EDGE_FLAGS, FIELD)");
            }
        }
    }

    bool m_binary = false;
    bool m_new_cells = false;
    struct Data {
        std::size_t begin = 0;    ///< where the values start
        std::int64_t count = 0;   ///< how many (0 for strings, bits, variants)
        std::uint64_t bytes = 0;  ///< binary: bytes per value; 0: ASCII words
        bool is_unsigned = false;
    } m_data;                   ///< the values of the last array walked
    std::int64_t m_cells = -1;  ///< the cells of the last CELLS, -1 before one
    std::int64_t m_types = -1;  ///< the types of the last CELL_TYPES, -1 before one
};

}  // namespace

void guard_legacy_vtk(const std::filesystem::path& file) {
    check_legacy_counts(file);
    const std::string text = read_file(file);
    LegacyWalk(file, text).run();
}

}  // namespace stab::mesh::detail
