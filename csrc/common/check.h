// Argument checks that raise std::invalid_argument with a sentence naming the argument.
// pybind11 turns std::invalid_argument into Python's ValueError.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace glc {

template <typename... Parts>
[[noreturn]] void ThrowInvalidArgument(const Parts&... parts) {
  std::ostringstream message;
  (message << ... << parts);
  throw std::invalid_argument(message.str());
}

}  // namespace glc

// GLC_CHECK_ARG(condition, "message parts", ...) throws when the condition is false.
#define GLC_CHECK_ARG(condition, ...)                         \
  do {                                                        \
    if (!(condition)) glc::ThrowInvalidArgument(__VA_ARGS__); \
  } while (false)
