// Small fixed-size vectors for host and device code.
#pragma once
#include "hd.h"

namespace hpv {

template <class T>
struct Vec3 {
  T x, y, z;
  HPV_HD Vec3() : x(0), y(0), z(0) {}
  HPV_HD Vec3(T a, T b, T c) : x(a), y(b), z(c) {}
  template <class U>
  HPV_HD explicit Vec3(const Vec3<U>& o) : x(T(o.x)), y(T(o.y)), z(T(o.z)) {}
  HPV_HD T operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  HPV_HD T& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

template <class T> HPV_HD Vec3<T> operator+(Vec3<T> a, Vec3<T> b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T> HPV_HD Vec3<T> operator-(Vec3<T> a, Vec3<T> b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T> HPV_HD Vec3<T> operator-(Vec3<T> a) { return {-a.x, -a.y, -a.z}; }
template <class T> HPV_HD Vec3<T> operator*(Vec3<T> a, T s) { return {a.x * s, a.y * s, a.z * s}; }
template <class T> HPV_HD Vec3<T> operator*(T s, Vec3<T> a) { return {a.x * s, a.y * s, a.z * s}; }
template <class T> HPV_HD Vec3<T> operator*(Vec3<T> a, Vec3<T> b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
template <class T> HPV_HD Vec3<T> operator/(Vec3<T> a, Vec3<T> b) { return {a.x / b.x, a.y / b.y, a.z / b.z}; }
template <class T> HPV_HD T dot(Vec3<T> a, Vec3<T> b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T> HPV_HD Vec3<T> cross(Vec3<T> a, Vec3<T> b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T> HPV_HD T length(Vec3<T> a) { return hsqrt(dot(a, a)); }
template <class T> HPV_HD Vec3<T> normalize(Vec3<T> a) {
  T l = length(a);
  return l > T(0) ? a * (T(1) / l) : a;
}

template <class T>
struct Vec4 {
  T x, y, z, w;
  HPV_HD Vec4() : x(0), y(0), z(0), w(0) {}
  HPV_HD Vec4(T a, T b, T c, T d) : x(a), y(b), z(c), w(d) {}
};

using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;
using Vec4f = Vec4<float>;
using Vec4d = Vec4<double>;

}  // namespace hpv
