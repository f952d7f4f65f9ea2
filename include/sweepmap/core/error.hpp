#pragma once
/// \file
/// Error types shared by every stage. Bad input (a file, a parameter, a command-line value) is
/// an InputError: the CLI prints its one-line message and exits 2. Anything else that escapes is
/// an internal failure (exit 1).

#include <stdexcept>
#include <string>

namespace sweepmap {

/// A problem with what the user gave us: the message names the file or field, the problem and,
/// where there is one, the fix.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A failure inside sweepmap or a library it uses (out of memory, an Embree device error, ...).
class InternalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace sweepmap
