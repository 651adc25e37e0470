// The kit's exception types. Every error names what was wrong and where, so a caller can show it as is.
#pragma once

#include <stdexcept>
#include <string>

namespace freemo {

/// Base of every exception the kit throws.
class error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A tensor of the wrong rank or size reached a layer, loss or optimiser. The message names the layer and both shapes.
class shape_error : public error {
 public:
  using error::error;
};

/// A file (checkpoint, .npy) is malformed, truncated, corrupt or belongs to something else.
class format_error : public error {
 public:
  using error::error;
};

/// The operating system refused a read or a write.
class io_error : public error {
 public:
  using error::error;
};

/// A value outside its documented range: an option, a hyper-parameter, a NaN where a number is required.
class value_error : public error {
 public:
  using error::error;
};

}  // namespace freemo
