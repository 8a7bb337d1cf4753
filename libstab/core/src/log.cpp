// SPDX-License-Identifier: MIT
#include "stab/core/log.hpp"

#include <utility>

namespace stab {
namespace {
LogSink& sink_ref() {
    static LogSink sink;
    return sink;
}
}  // namespace

void set_log_sink(LogSink sink) { sink_ref() = std::move(sink); }

void log(LogLevel level, std::string_view message) {
    if (auto& s = sink_ref())
        s(level, message);
}

}  // namespace stab
