// The C++/OpenMP candidate of benchmarks/hash_grid_backends.py (torch load_inline).
#include <torch/extension.h>
#include <algorithm>
#include <cmath>
static inline void corners(const float* q, int64_t r, bool dense, int64_t mask, int64_t* rows,
                           float* w) {
  const float s = 0.5f * (float)r;
  int64_t i[3]; float f[3];
  for (int a = 0; a < 3; ++a) {
    const float x = (std::min(std::max(q[a], -1.f), 1.f) + 1.f) * s;
    const float lo = std::min(std::floor(x), (float)(r - 1));  // far face stays in last cell
    i[a] = (int64_t)lo; f[a] = x - lo;
  }
  for (int c = 0; c < 8; ++c) {  // x slowest, z fastest, as the reference
    const int64_t x = i[0] + (c >> 2 & 1), y = i[1] + (c >> 1 & 1), z = i[2] + (c & 1);
    rows[c] = dense ? x + (r + 1) * (y + (r + 1) * z)
                    : (x ^ (y * 2654435761LL) ^ (z * 805459861LL)) & mask;
    const float wx = c & 4 ? f[0] : 1.f - f[0], wy = c & 2 ? f[1] : 1.f - f[1];
    w[c] = (wx * wy) * (c & 1 ? f[2] : 1.f - f[2]);
  }
}
torch::Tensor encode(torch::Tensor p, torch::Tensor table, torch::Tensor res, torch::Tensor dense,
                     int64_t mask, int64_t nt) {
  const int64_t n = p.size(0), L = res.size(0), F = table.size(1);
  auto out = torch::empty({n, L * F}, p.options());
  const float *P = p.data_ptr<float>(), *T = table.data_ptr<float>();
  const int64_t* R = res.data_ptr<int64_t>(); const uint8_t* D = dense.data_ptr<uint8_t>();
  float* O = out.data_ptr<float>();
  #pragma omp parallel for num_threads(nt) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    int64_t rows[8]; float w[8];
    for (int64_t l = 0; l < L; ++l) {
      corners(P + 3 * i, R[l], D[l], mask, rows, w);
      for (int64_t f = 0; f < F; ++f) {
        float acc = 0.f;
        for (int c = 0; c < 8; ++c) acc += w[c] * T[(l * (mask + 1) + rows[c]) * F + f];
        O[(i * L + l) * F + f] = acc;
      }
    }
  }
  return out;
}
torch::Tensor table_grad(torch::Tensor p, torch::Tensor g, torch::Tensor res, torch::Tensor dense,
                         int64_t mask, int64_t F, int64_t nt) {
  const int64_t n = p.size(0), L = res.size(0);
  auto grad = torch::zeros({L * (mask + 1), F}, p.options());
  const float *P = p.data_ptr<float>(), *G = g.data_ptr<float>();
  const int64_t* R = res.data_ptr<int64_t>(); const uint8_t* D = dense.data_ptr<uint8_t>();
  float* GT = grad.data_ptr<float>();
  #pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int64_t l = 0; l < L; ++l) {
    int64_t rows[8]; float w[8];
    for (int64_t i = 0; i < n; ++i) {
      corners(P + 3 * i, R[l], D[l], mask, rows, w);
      for (int64_t f = 0; f < F; ++f) {
        const float gv = G[(i * L + l) * F + f];
        for (int c = 0; c < 8; ++c) GT[(l * (mask + 1) + rows[c]) * F + f] += w[c] * gv;
      }
    }
  }
  return grad;
}
