// sprune: the affine transform that places an object in the world, one
// shape for every stage that moves points, measures lengths or turns
// normals and directions (the renderer, chunks.h).
#pragma once

#include <array>
#include <cmath>

#include "sprune/common.h"

namespace sprune {

// Affine object-to-world map, row-major 3x4: p' = M p (last column translation).
struct affine {
    std::array<float, 12> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};  // default: the identity

    vec3f apply(vec3f p) const {
        return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
    }
    // The bounds of a box's eight corners, moved (empty stays empty).
    bounds3f apply(const bounds3f& b) const {
        bounds3f out;
        if (!b.empty())
            for (int corner = 0; corner < 8; ++corner)
                out.add(apply(b.corner(corner)));
        return out;
    }
    bool identity() const { return m == affine{}.m; }
    // A direction (a tangent) moved by the linear part alone, not normalised.
    vec3f apply_direction(vec3f d) const {
        return {m[0] * d.x + m[1] * d.y + m[2] * d.z, m[4] * d.x + m[5] * d.y + m[6] * d.z,
                m[8] * d.x + m[9] * d.y + m[10] * d.z};
    }

    // The cofactor matrix of the linear part, row-major 3x3 (in double: the
    // products of two floats are exact).
    std::array<double, 9> cofactors() const {
        auto a = [&](int r, int c) { return double(m[size_t(4 * r + c)]); };
        std::array<double, 9> out;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) {
                int r1 = (r + 1) % 3, r2 = (r + 2) % 3, c1 = (c + 1) % 3, c2 = (c + 2) % 3;
                out[size_t(3 * r + c)] = a(r1, c1) * a(r2, c2) - a(r1, c2) * a(r2, c1);
            }
        return out;
    }
    // The linear part's determinant.
    double determinant() const {
        const std::array<double, 9> c = cofactors();
        return double(m[0]) * c[0] + double(m[1]) * c[1] + double(m[2]) * c[2];
    }
    // The length scale: cube root of the linear part's |determinant|.
    double scale() const { return std::cbrt(std::fabs(determinant())); }

    // Object to world for normals: the cofactor matrix (the inverse
    // transpose times the determinant; its sign and size do not matter to a
    // two-sided normal that is normalised).
    std::array<float, 9> normal_matrix() const {
        const std::array<double, 9> c = cofactors();
        std::array<float, 9> out;
        for (size_t i = 0; i < 9; ++i) out[i] = float(c[i]);
        return out;
    }
    // A world direction in the object's frame: the inverse of the linear
    // part (the transposed cofactors over the determinant) applied to d,
    // normalised; d itself where the linear part is singular.
    vec3f inverse_direction(vec3f d) const {
        const std::array<double, 9> c = cofactors();
        const double det = determinant();
        if (!(std::fabs(det) > 0)) return d;
        const double x = (c[0] * d.x + c[3] * d.y + c[6] * d.z) / det;
        const double y = (c[1] * d.x + c[4] * d.y + c[7] * d.z) / det;
        const double z = (c[2] * d.x + c[5] * d.y + c[8] * d.z) / det;
        return normalize(vec3f{float(x), float(y), float(z)});
    }
};

}  // namespace sprune
