// Side-by-side reference: Pinocchio's C++ RNEA, CRBA and ABA on the same robot and inputs as
// sim-plant/benches/dynamics.rs (q_i = 0.4 + 0.15 i, dq_i = 0.8 - 0.3 i, ddq_i = -1 + 0.5 i,
// tau_i = 2 - 0.7 i). Build and run with ./run.sh (needs `pip install pin cmeel-eigen`).
// The model comes from Pinocchio's own URDF parser, through Python (the pip wheels ship no
// urdfdom headers), saved with Model::saveToBinary. Prints the median over 51 batches per call.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

template <typename F>
double median_ns(F f) {
  const int batches = 51, calls = 20000;
  std::vector<double> t(batches);
  for (int w = 0; w < calls; ++w) f();
  for (int b = 0; b < batches; ++b) {
    auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < calls; ++k) f();
    auto end = std::chrono::steady_clock::now();
    t[b] = std::chrono::duration<double, std::nano>(end - start).count() / calls;
  }
  std::nth_element(t.begin(), t.begin() + batches / 2, t.end());
  return t[batches / 2];
}

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s MODEL.bin\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  pinocchio::Data data(model);
  const int n = model.nv;
  Eigen::VectorXd q(n), dq(n), ddq(n), tau(n);
  for (int i = 0; i < n; ++i) {
    q[i] = 0.4 + 0.15 * i;
    dq[i] = 0.8 - 0.3 * i;
    ddq[i] = -1.0 + 0.5 * i;
    tau[i] = 2.0 - 0.7 * i;
  }
  volatile double sink = 0;
  double rnea = median_ns([&] { sink = pinocchio::rnea(model, data, q, dq, ddq)[0]; });
  double crba = median_ns([&] { sink = pinocchio::crba(model, data, q)(0, 0); });
  double aba = median_ns([&] { sink = pinocchio::aba(model, data, q, dq, tau)[0]; });
  std::printf("pinocchio %s nv=%d: rnea %.1f ns, crba %.1f ns, aba %.1f ns (median per call)\n", argv[1], n, rnea,
              crba, aba);
  return 0;
}
