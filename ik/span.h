// A non-owning view of contiguous elements (std::span is C++20; this project is C++17).
#pragma once

#include <array>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace mocap {

template <typename T>
class Span {
 public:
  Span() = default;
  Span(T* data, size_t size) : data_(data), size_(size) {}
  template <typename U, typename = std::enable_if_t<std::is_same_v<std::remove_const_t<T>, U>>>
  Span(std::vector<U>& v) : data_(v.data()), size_(v.size()) {}
  template <typename U, typename = std::enable_if_t<std::is_same_v<std::remove_const_t<T>, U> &&
                                                    std::is_const_v<T>>>
  Span(const std::vector<U>& v) : data_(v.data()), size_(v.size()) {}
  template <size_t N>
  Span(std::array<std::remove_const_t<T>, N>& a) : data_(a.data()), size_(N) {}
  // A Span<T> converts to a Span<const T>.
  template <typename U, typename = std::enable_if_t<std::is_same_v<const U, T> && !std::is_same_v<U, T>>>
  Span(Span<U> other) : data_(other.data()), size_(other.size()) {}

  T* data() const { return data_; }
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  T& operator[](size_t i) const { return data_[i]; }
  T* begin() const { return data_; }
  T* end() const { return data_ + size_; }
  Span subspan(size_t offset, size_t count) const { return Span(data_ + offset, count); }

 private:
  T* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace mocap
