// SPDX-License-Identifier: MIT
// The guard of .vtu input: what vtkXMLUnstructuredGridReader 9.1 relies on without checking,
// checked before it reads the file (vtk_guards.hpp says why there is a guard at all).
//
// Three passes over the XML, cheapest first: the attribute values VTK dereferences
// (check_xml_attributes), the element tree and its String arrays (scan_xml), and the block
// headers of compressed arrays (check_compressed_blocks, vtu_blocks.cpp); then the counts of each <Piece>
// against the file's size (guard_vtu).

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ios>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "text_reader.hpp"
#include "vtk_guards.hpp"

namespace stab::mesh::detail {

namespace {

/// "<name>", spelled so that GCC 12 raises no false -Wrestrict warning.
std::string bracketed(std::string_view name) {
    std::string s(1, '<');
    s += name;
    s += '>';
    return s;
}

/// Refuse attribute values that vtkXMLReader does not check before it relies on them: VTK 9.1
/// dereferences a null pointer on an unknown compressor class or array type.
void check_xml_attributes(const std::filesystem::path& file, std::string_view head) {
    const auto check = [&](std::string_view tag, std::string_view element, std::string_view name,
                           std::initializer_list<std::string_view> allowed) {
        const auto value = attribute(tag, name);
        if (!value)
            return;
        for (const auto a : allowed)
            if (*value == a)
                return;
        fail(file, bracketed(element) + " has " + std::string(name) + "=" + printable(*value) +
                       ", which VTK cannot read (corrupt file?)");
    };
    if (const auto at = head.find("<VTKFile"); at != std::string_view::npos) {
        const std::string_view tag = head.substr(at, head.find('>', at) - at);
        check(tag, "VTKFile", "compressor",
              {"vtkZLibDataCompressor", "vtkLZ4DataCompressor", "vtkLZMADataCompressor"});
        check(tag, "VTKFile", "header_type", {"UInt32", "UInt64"});
        check(tag, "VTKFile", "byte_order", {"LittleEndian", "BigEndian"});
    }
    for (const std::string_view element : {"<DataArray", "<Array"}) {
        for (auto at = head.find(element); at != std::string_view::npos; at = head.find(element, at + 1)) {
            const std::string_view tag = head.substr(at, head.find('>', at) - at);
            const std::string_view name = element.substr(1);
            if (!attribute(tag, "type"))
                fail(file,
                     bracketed(name) + " without a type attribute, which VTK cannot read (corrupt file?)");
            check(tag, name, "type",
                  {"Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Float32",
                   "Float64", "String", "Bit"});
            check(tag, name, "format", {"ascii", "binary", "appended"});
            // VTK reads an array without a format as it guesses (fuzz_vtu: an appended one, past
            // every check here, read as zlib from an LZ4 file, 4 GB asked).
            if (!attribute(tag, "format"))
                fail(file,
                     bracketed(name) +
                         (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                         " without a format attribute, which VTK cannot read (corrupt file?)");
            const auto components = number_after(tag, "NumberOfComponents=\"");
            if (components && (*components < 1 || *components > 1000000))
                fail(file, bracketed(name) + " has NumberOfComponents " + std::to_string(*components) +
                               " (corrupt file?)");
            const auto tuples = number_after(tag, "NumberOfTuples=\"");
            if (tuples && *tuples < 0)
                fail(file, bracketed(name) + " has a negative NumberOfTuples");
            const auto offset = number_after(tag, " offset=\"");
            if (offset && *offset < 0)
                fail(file, bracketed(name) + " has a negative offset");
            // VTK reads an appended array without its offset from wherever it is (fuzz_vtu: a
            // block count from there made it ask for 2 GB).
            if (attribute(tag, "format") == std::optional<std::string_view>("appended") && !offset)
                fail(file,
                     bracketed(name) +
                         (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                         " has format=\"appended\" but no offset (corrupt file?)");
        }
    }
}

/// The attributes of a tag (what follows its name), as XML reads them: name, '=', a value in
/// single or double quotes, with blanks between; nothing if that is not what is there or a name
/// repeats (the parser refuses both). Values are returned as written, entities not decoded (a
/// type spelled with one is refused by the caller).
std::optional<std::vector<std::pair<std::string_view, std::string_view>>> xml_attributes(
    std::string_view text) {
    std::vector<std::pair<std::string_view, std::string_view>> out;
    std::size_t i = 0;
    const auto blanks = [&] {
        while (i < text.size() && (text[i] == ' ' || text[i] == '\t' || text[i] == '\n' || text[i] == '\r'))
            ++i;
    };
    while (true) {
        const std::size_t before = i;
        blanks();
        if (i == text.size())
            return out;
        if (i == before && !out.empty())
            return std::nullopt;  // two attributes need a blank between
        const std::size_t key_begin = i;
        while (i < text.size() && text[i] != '=' && text[i] != ' ' && text[i] != '\t' && text[i] != '\n' &&
               text[i] != '\r')
            ++i;
        const std::string_view key = text.substr(key_begin, i - key_begin);
        blanks();
        if (key.empty() || i == text.size() || text[i] != '=')
            return std::nullopt;
        ++i;
        blanks();
        if (i == text.size() || (text[i] != '"' && text[i] != '\''))
            return std::nullopt;
        const char quote = text[i++];
        const std::size_t end = text.find(quote, i);
        if (end == std::string_view::npos)
            return std::nullopt;
        for (const auto& kv : out)
            if (kv.first == key)
                return std::nullopt;
        out.emplace_back(key, text.substr(i, end - i));
        i = end + 1;
    }
}

/// An attribute value as the XML parser hands it to VTK: the five named entities and numeric
/// character references decoded (to compare names; an unknown entity is kept as written).
std::string xml_unescaped(std::string_view v) {
    std::string out;
    for (std::size_t i = 0; i < v.size(); ++i) {
        const std::size_t semi = v[i] == '&' ? v.find(';', i) : std::string_view::npos;
        if (semi == std::string_view::npos) {
            out += v[i];
            continue;
        }
        const std::string_view entity = v.substr(i + 1, semi - i - 1);
        std::uint32_t code = 0;
        bool known = true;
        if (entity == "amp")
            code = '&';
        else if (entity == "lt")
            code = '<';
        else if (entity == "gt")
            code = '>';
        else if (entity == "quot")
            code = '"';
        else if (entity == "apos")
            code = '\'';
        else if (entity.size() > 1 && entity[0] == '#') {
            const bool hex = entity[1] == 'x' || entity[1] == 'X';
            const std::string_view digits = entity.substr(hex ? 2 : 1);
            const auto [ptr, ec] =
                std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
            known = ec == std::errc() && ptr == digits.data() + digits.size() && !digits.empty();
        } else {
            known = false;
        }
        if (!known) {
            out += v[i];
            continue;
        }
        if (code < 0x80) {
            out += static_cast<char>(code);
        } else {  // UTF-8, as expat reports it
            std::string u;
            if (code < 0x800)
                u = {static_cast<char>(0xC0 | (code >> 6)), static_cast<char>(0x80 | (code & 63))};
            else if (code < 0x10000)
                u = {static_cast<char>(0xE0 | (code >> 12)), static_cast<char>(0x80 | ((code >> 6) & 63)),
                     static_cast<char>(0x80 | (code & 63))};
            else
                u = {static_cast<char>(0xF0 | (code >> 18)), static_cast<char>(0x80 | ((code >> 12) & 63)),
                     static_cast<char>(0x80 | ((code >> 6) & 63)), static_cast<char>(0x80 | (code & 63))};
            out += u;
        }
        i = semi;
    }
    return out;
}

/// Walk the XML of a .vtu as vtkXMLUnstructuredGridReader sees it and return the String arrays,
/// as byte ranges (each whole element) to blank before VTK reads the file.
/// - Each element must be one VTK reads where it stands (VTKFile > UnstructuredGrid > FieldData,
///   Piece > PointData, CellData, Points, Cells > DataArray or Array): vtkXMLReader 9.1
///   dereferenced a null pointer on another element inside FieldData (found by fuzz_vtu). What
///   an array holds (its data, InformationKey elements) is not looked into.
/// - vtkXMLReader 9.1 writes past a String array whose data hold more strings than it declares
///   (a heap overflow, found by fuzz_vtu); counting them would mean decoding every encoding and
///   compressor. stab reads no string array, so none reaches VTK: those of FieldData, PointData
///   and CellData are blanked (spaces, so every offset stays), and one where a mesh needs numbers
///   (Points, Cells, the point array 'fixed') is refused.
std::vector<std::pair<std::size_t, std::size_t>> scan_xml(const std::filesystem::path& file,
                                                          std::string_view xml) {
    std::vector<std::pair<std::size_t, std::size_t>> spans;
    std::vector<std::string_view> open;      // the elements open at this point, outermost first
    std::vector<std::string> section_names;  // the array names of the section open now, decoded
    const auto parent_may_hold = [](std::string_view parent, std::string_view child) {
        if (child == "VTKFile")
            return parent.empty();
        if (child == "UnstructuredGrid" || child == "AppendedData")
            return parent == "VTKFile";
        if (child == "Piece")
            return parent == "UnstructuredGrid";
        if (child == "FieldData")
            return parent == "UnstructuredGrid" || parent == "Piece";
        if (child == "PointData" || child == "CellData" || child == "Points" || child == "Cells")
            return parent == "Piece";
        if (child == "DataArray" || child == "Array")
            return parent == "FieldData" || parent == "PointData" || parent == "CellData" ||
                   parent == "Points" || parent == "Cells";
        return false;
    };
    for (std::size_t at = xml.find('<'); at != std::string_view::npos; at = xml.find('<', at + 1)) {
        if (xml.substr(at, 4) == "<!--") {  // a comment
            const std::size_t end = xml.find("-->", at + 4);
            if (end == std::string_view::npos)
                return spans;  // the parser refuses it
            at = end + 2;
            continue;
        }
        if (xml.substr(at, 2) == "<?")
            continue;  // the XML declaration
        if (xml.substr(at, 2) == "<!")
            fail(file, "a <!...> declaration or CDATA section, which a VTK file does not hold");
        const bool closing_tag = xml.substr(at, 2) == "</";
        const std::size_t name_begin = at + (closing_tag ? 2 : 1);
        std::size_t name_end = name_begin;
        while (name_end < xml.size() && !std::isspace(static_cast<unsigned char>(xml[name_end])) &&
               xml[name_end] != '>' && xml[name_end] != '/')
            ++name_end;
        const std::string_view name = xml.substr(name_begin, name_end - name_begin);
        if (closing_tag) {
            if (open.empty() || open.back() != name)
                return spans;  // mismatched: the parser refuses it
            open.pop_back();
            continue;
        }
        std::size_t tag_end = name_end;  // the '>' that ends the tag, outside quoted values
        for (char quote = 0; tag_end < xml.size() && (quote || xml[tag_end] != '>'); ++tag_end)
            if (xml[tag_end] == '"' || xml[tag_end] == '\'')
                quote = quote == 0 ? xml[tag_end] : quote == xml[tag_end] ? 0 : quote;
        if (tag_end >= xml.size())
            return spans;  // the parser refuses it
        const std::string_view tag = xml.substr(at, tag_end - at);
        const bool self_closing = tag.back() == '/';
        const std::string_view parent = open.empty() ? std::string_view() : open.back();
        if (!parent_may_hold(parent, name))
            fail(file,
                 bracketed(name) +
                     (parent.empty() ? std::string(" as the root element") : " inside " + bracketed(parent)) +
                     ", which a VTK UnstructuredGrid file does not hold (corrupt file?)");
        if (name == "AppendedData")
            return spans;  // raw data from here on
        if (name != "DataArray" && name != "Array") {
            section_names.clear();  // a new element: a new section, or none
            if (!self_closing)
                open.push_back(name);
            at = tag_end;
            continue;
        }
        std::size_t end = tag_end + 1;  // past the whole array: its data are not XML elements
        if (!self_closing) {
            const std::string closing = "</" + std::string(name) + ">";
            const std::size_t close = xml.find(closing, end);
            if (close == std::string_view::npos)
                return spans;  // the parser refuses it
            end = close + closing.size();
        }
        const auto attributes =
            xml_attributes(tag.substr(name_end - at, tag.size() - (name_end - at) - (self_closing ? 1 : 0)));
        if (!attributes)
            fail(file,
                 bracketed(name) + " inside " + bracketed(parent) + ": malformed attributes (corrupt file?)");
        const auto value_of = [&](std::string_view key) -> std::optional<std::string_view> {
            for (const auto& [k, v] : *attributes)
                if (k == key)
                    return v;
            return std::nullopt;
        };
        // vtkXMLReader keeps one output array per name: a second array of the same name in a
        // PointData, CellData or FieldData section is read into none (fuzz_vtu: a null
        // dereference in ReadArrayForCells). Each must be named, once.
        if (parent == "PointData" || parent == "CellData" || parent == "FieldData") {
            const auto array_name = value_of("Name");
            if (!array_name || array_name->empty())
                fail(file, bracketed(name) + " without a Name in " + bracketed(parent) + " (corrupt file?)");
            const std::string decoded = xml_unescaped(*array_name);
            if (std::find(section_names.begin(), section_names.end(), decoded) != section_names.end())
                fail(file, "two arrays named " + printable(decoded) + " in one " + bracketed(parent) +
                               " (corrupt file?)");
            section_names.push_back(decoded);
        }
        if (const auto type = value_of("type"); type && type->find('&') != std::string_view::npos)
            fail(file, bracketed(name) + " inside " + bracketed(parent) + ": its type " + printable(*type) +
                           " is spelled with an XML entity (corrupt file?)");
        if (value_of("type") == std::optional<std::string_view>("String")) {
            const std::string where = "a String " + bracketed(name) + " in " + bracketed(parent);
            if (parent == "Points" || parent == "Cells")
                fail(file, where + ": VTK reads a mesh's points and cells as numbers (corrupt file?)");
            if (parent == "PointData" && value_of("Name") == std::optional<std::string_view>("fixed"))
                fail(file, where + " named 'fixed': it must hold integers 0 or 1");
            spans.emplace_back(at, end);
        }
        at = end - 1;
    }
    return spans;
}

}  // namespace

/// Refuse NumberOfPoints / NumberOfCells that no file of this size could hold. Compressed
/// arrays can be small, so the bound is loose (10⁵ : 1 on 12 bytes a point, 6 a cell): it stops
/// absurd counts from a corrupt header, not merely large ones.
/// Returns the String arrays to blank (scan_xml).
std::vector<std::pair<std::size_t, std::size_t>> guard_vtu(const std::filesystem::path& file) {
    const std::string head = head_of(file, header_scan_bytes);
    std::string_view xml = head;
    xml = xml.substr(0, xml.find("<AppendedData"));  // the binary data after it is not XML
    check_xml_attributes(file, xml);
    std::vector<std::pair<std::size_t, std::size_t>> strings;
    if (head.size() == std::filesystem::file_size(file) || head.find("<AppendedData") != std::string::npos) {
        strings = scan_xml(file, xml);
    } else {  // XML longer than the head (large inline arrays): all of it
        const std::string text = read_file(file);
        strings = scan_xml(file, std::string_view(text).substr(0, text.find("<AppendedData")));
    }
    check_compressed_blocks(file, head);
    const auto size = static_cast<double>(std::filesystem::file_size(file));
    for (std::size_t at = head.find("<Piece"); at != std::string::npos; at = head.find("<Piece", at + 1)) {
        const std::string_view tag = std::string_view(head).substr(at, head.find('>', at) - at);
        const auto points = number_after(tag, "NumberOfPoints=\"");
        const auto cells = number_after(tag, "NumberOfCells=\"");
        if ((points && *points < 0) || (cells && *cells < 0))
            fail(file, "a <Piece> declares a negative or malformed NumberOfPoints or NumberOfCells");
        const double raw = 12.0 * double(points.value_or(0)) + 6.0 * double(cells.value_or(0));
        if (raw > 1e5 * size)
            fail(file, "a <Piece> declares " + std::to_string(points.value_or(0)) + " points and " +
                           std::to_string(cells.value_or(0)) + " cells, more than a file of " +
                           std::to_string(std::int64_t(size)) + " bytes can hold (corrupt header?)");
    }
    return strings;
}

}  // namespace stab::mesh::detail
