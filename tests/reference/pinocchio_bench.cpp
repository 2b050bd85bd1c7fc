// Pinocchio's own C++ time for the calls quadcore benchmarks, in a tight loop
// (no Python in the way). Built by bench_dynamics.py against the `pin` wheel.
//
// usage: pinocchio_bench URDF LINK1 X Y Z LINK2 X Y Z LINK3 X Y Z LINK4 X Y Z
// prints one JSON line per algorithm: median and p99 in microseconds.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace pin = pinocchio;

static const int kBatch = 20;
static const int kSamples = 2000;

static void report(const char* alg, const std::function<void(int)>& f) {
  for (int i = 0; i < 2000; ++i) f(i);
  std::vector<double> s;
  s.reserve(kSamples);
  for (int k = 0; k < kSamples; ++k) {
    auto t0 = std::chrono::steady_clock::now();
    for (int j = 0; j < kBatch; ++j) f(k * kBatch + j);
    auto t1 = std::chrono::steady_clock::now();
    s.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / kBatch);
  }
  std::sort(s.begin(), s.end());
  std::printf("{\"algorithm\":\"%s\",\"median_us\":%.4f,\"p99_us\":%.4f}\n", alg, s[s.size() / 2],
              s[static_cast<size_t>(0.99 * (s.size() - 1))]);
}

int main(int argc, char** argv) {
  if (argc != 18) {
    std::fprintf(stderr, "usage: %s URDF (LINK X Y Z) x4\n", argv[0]);
    return 2;
  }
  pin::Model model;
  pin::urdf::buildModel(argv[1], pin::JointModelFreeFlyer(), model);
  std::vector<pin::FrameIndex> feet;
  for (int k = 0; k < 4; ++k) {
    const char* link = argv[2 + 4 * k];
    pin::FrameIndex fid = model.getFrameId(link);
    const pin::Frame& f = model.frames[fid];
    pin::SE3 offset(Eigen::Matrix3d::Identity(),
                    Eigen::Vector3d(std::atof(argv[3 + 4 * k]), std::atof(argv[4 + 4 * k]),
                                    std::atof(argv[5 + 4 * k])));
    feet.push_back(model.addFrame(pin::Frame(std::string("foot") + std::to_string(k), f.parentJoint,
                                             fid, f.placement * offset, pin::OP_FRAME)));
  }
  pin::Data data(model);
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  const int n = 64;
  std::vector<Eigen::VectorXd> qs, vs, as;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd q(model.nq), v(model.nv), a(model.nv);
    for (int j = 0; j < model.nq; ++j) q[j] = uni(gen);
    q.segment<4>(3).normalize();
    for (int j = 0; j < model.nv; ++j) {
      v[j] = uni(gen);
      a[j] = uni(gen);
    }
    qs.push_back(q);
    vs.push_back(v);
    as.push_back(a);
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  pin::Data::Matrix6x J(6, model.nv);
  double sink = 0.0;
  report("rnea", [&](int i) { sink += pin::rnea(model, data, qs[i % n], vs[i % n], as[i % n])[0]; });
  report("crba", [&](int i) { sink += pin::crba(model, data, qs[i % n])(0, 1); });
  report("aba", [&](int i) { sink += pin::aba(model, data, qs[i % n], vs[i % n], as[i % n])[0]; });
  report("feet", [&](int i) {
    pin::forwardKinematics(model, data, qs[i % n], vs[i % n], zero);
    pin::computeJointJacobians(model, data, qs[i % n]);
    pin::updateFramePlacements(model, data);
    for (pin::FrameIndex f : feet) {
      J.setZero();
      pin::getFrameJacobian(model, data, f, pin::LOCAL_WORLD_ALIGNED, J);
      sink += J(0, 0);
      sink += pin::getFrameClassicalAcceleration(model, data, f, pin::LOCAL_WORLD_ALIGNED).linear()[0];
    }
  });
  std::fprintf(stderr, "checksum %g\n", sink);
  return 0;
}
