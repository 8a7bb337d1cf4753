// SPDX-License-Identifier: MIT
#pragma once
/// Libraries never print: they report through a sink that the host program installs.
/// The tools connect it to stderr. The default sink discards everything.

#include <functional>
#include <string_view>

namespace stab {

enum class LogLevel { debug, info, warning, error };

/// Receives every message a library emits. Must be thread-safe if the host logs from threads.
using LogSink = std::function<void(LogLevel, std::string_view)>;

/// Install `sink` (an empty function restores the silent default). Not thread-safe against
/// concurrent logging: set it once at start-up.
void set_log_sink(LogSink sink);

/// Send one message to the installed sink.
void log(LogLevel level, std::string_view message);

/// Progress of long work: done out of total. The tools draw a bar on a terminal.
using ProgressSink = std::function<void(std::size_t done, std::size_t total)>;

}  // namespace stab
