// Errors as values, for every edge where input or hardware can be wrong (I2C, decoding, files,
// commands): one type for the whole tree. A real-time loop never sees an exception from these.
#pragma once

#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace jetswarm {

/// What went wrong: a code (an errno for a failed system call, an HTTP status for a refused command,
/// 0 when there is none) and a message for a person that names what was involved.
struct Error {
  int code = 0;
  std::string message;
};

/// A T or an E (by default an Error). `Result<>` is "done or an error"; return `{}` for done.
template <class T = void, class E = Error>
class [[nodiscard]] Result {
  static_assert(!std::is_same_v<T, E>, "a value and an error of the same type cannot be told apart");

 public:
  Result(T value) : v_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: a value is a success
  Result(E error) : v_(std::in_place_index<1>, std::move(error)) {}  // NOLINT: so is an error a failure
  static Result failure(E error) { return Result(std::move(error)); }
  /// An Error from a message (and a code).
  static Result failure(std::string message, int code = 0) requires std::is_same_v<E, Error> {
    return Result(Error{code, std::move(message)});
  }

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  const T& value() const& { return std::get<0>(v_); }
  T& value() & { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  const E& error() const { return std::get<1>(v_); }
  const T* operator->() const { return &std::get<0>(v_); }
  T* operator->() { return &std::get<0>(v_); }
  const T& operator*() const& { return std::get<0>(v_); }
  T& operator*() & { return std::get<0>(v_); }

 private:
  std::variant<T, E> v_;
};

template <class E>
class [[nodiscard]] Result<void, E> {
 public:
  Result() = default;
  Result(E error) : error_(std::move(error)) {}  // NOLINT: an error is a failure
  static Result failure(E error) { return Result(std::move(error)); }
  static Result failure(std::string message, int code = 0) requires std::is_same_v<E, Error> {
    return Result(Error{code, std::move(message)});
  }

  bool ok() const { return !error_.has_value(); }
  explicit operator bool() const { return ok(); }
  const E& error() const { return *error_; }

 private:
  std::optional<E> error_;
};

}  // namespace jetswarm

/// Returns the error of a failed Result from the enclosing function (whose return type is a Result
/// with the same error type).
#define JETSWARM_TRY(expr)                 \
  do {                                     \
    auto jetswarm_try_result_ = (expr);    \
    if (!jetswarm_try_result_.ok()) {      \
      return jetswarm_try_result_.error(); \
    }                                      \
  } while (false)
