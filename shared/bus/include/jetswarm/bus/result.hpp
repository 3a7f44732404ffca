// A value or an error, for the edges where input can be wrong (decoding, key files).
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace jetswarm::bus {

/// Holds either a T or an E. No exceptions: check ok() before value().
template <class T, class E = std::string>
class Result {
 public:
  Result(T value) : v_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit by design
  static Result failure(E error) { return Result(std::in_place_index<1>, std::move(error)); }

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  const T& value() const& { return std::get<0>(v_); }
  T& value() & { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  const E& error() const { return std::get<1>(v_); }
  const T* operator->() const { return &std::get<0>(v_); }
  const T& operator*() const { return std::get<0>(v_); }

 private:
  template <std::size_t I, class A>
  Result(std::in_place_index_t<I> i, A&& a) : v_(i, std::forward<A>(a)) {}
  std::variant<T, E> v_;
};

/// The success value of a Result<Ok, E> for operations that return nothing.
struct Ok {};

}  // namespace jetswarm::bus
