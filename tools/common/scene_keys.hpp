// SPDX-License-Identifier: MIT
#pragma once
/// The one table of scene keys (docs/scene-files.md): for each key its section and name in a
/// file, its command-line option, its help text, how its value is parsed and where it is
/// stored, and how the stored value reads back. The parser, the help text, the defaults the
/// help shows and `describe` all come from this table, so none of them can name a key or a
/// default the others do not know.
///
/// A default is not written here: it is what the libraries' settings structs default to,
/// read back through `show`. Where a tool deliberately starts from another value, the key says
/// so (`tool_default` and `why`), and the help prints both defaults and the reason.

#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "scene.hpp"

namespace stab::tools::scene_keys {

/// One value of a key as read: its text and where it came from.
struct Value {
    std::string text;
    std::string where;           ///< "command line" or the scene file's path
    std::filesystem::path base;  ///< the scene file's folder: relative paths in a file start there
    bool on_command_line() const { return where == "command line"; }
};

/// How many values a key takes.
enum class Arity : std::uint8_t {
    one,         ///< one value: a number, a word, a path
    numbers,     ///< one list of numbers: on the command line its tokens may follow the option
    repeatable,  ///< a list of numbers per occurrence, given any number of times
};

struct Key;
using Store = void (*)(Scene&, const Key&, const Value&);
using Show = std::string (*)(const Scene&);

struct Key {
    const char* section;  ///< [section] in a file
    const char* name;     ///< the key in its section
    const char* cli;      ///< the command-line option, without "--"
    const char* help;     ///< what it means; the default is appended from `show`
    Arity arity;
    Store store;          ///< parse a value into the scene; throws UsageError naming the key
    Show show = nullptr;  ///< the stored value as text; nullptr: a key without a default (a file, a set, a
                          ///< list of events)
    const char* tool_default =
        nullptr;                ///< the tools' own default, a value `store` parses; nullptr: the library's
    const char* why = nullptr;  ///< with tool_default: why the tools differ from the library

    std::string file_key() const { return std::string(section) + "." + name; }
};

/// Every scene key, in the order the parser applies them (and the help lists them).
std::span<const Key> table();

/// The key `section.name`, or nullptr.
const Key* find(std::string_view file_key);

/// The option's help: its text, then "(default X)" from `show` on `defaults`; with a tool
/// default, also the library's default (from `show` on a value-initialised Scene) and why.
std::string help(const Key& key, const Scene& defaults);

/// A number the way the help and the docs write it: 1e-4, 0.25, 10000.
std::string format_number(double value);

/// Throw the UsageError every bad value gets: "<where>: <key> = '<text>': <why>", the key as
/// `--option (section.name)` when it came from the command line.
[[noreturn]] void bad(const std::string& where, const std::string& file_key, const std::string& text,
                      const std::string& why);

}  // namespace stab::tools::scene_keys
