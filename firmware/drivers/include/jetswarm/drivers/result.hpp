// Errors as values for the drivers: a real-time loop must never see an exception from I2C.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace jetswarm::drivers {

/// What went wrong: the errno that caused it (0 when it was not a system call) and a message for a
/// person that names the bus, the address and the register involved.
struct Error {
  int code = 0;
  std::string message;
};

/// A value or an Error. Result<> (void) is "done or an Error".
template <class T = void>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor): a value is a success
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  const T& value() const& { return std::get<0>(v_); }
  T& value() & { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : error_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return !error_.has_value(); }
  explicit operator bool() const { return ok(); }
  const Error& error() const { return *error_; }

 private:
  std::optional<Error> error_;
};

}  // namespace jetswarm::drivers

/// Returns the error of a failed Result from the enclosing function (whose return type is any Result).
#define JETSWARM_DRIVERS_TRY(expr)                 \
  do {                                             \
    auto jetswarm_drivers_try_result_ = (expr);    \
    if (!jetswarm_drivers_try_result_.ok()) {      \
      return jetswarm_drivers_try_result_.error(); \
    }                                              \
  } while (false)
