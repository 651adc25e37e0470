// PyTorch parity of the losses: MSE (with and without mask), L1, the KL divergence to N(0, I) and the
// reparameterisation with a given eps, against the goldens of tests/reference/make_goldens.py (float and double;
// tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include "freemo/nn/loss.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_loss {

using namespace freemo;
using namespace freemo::nn;
using namespace freemo::golden;

TEST_CASE_TEMPLATE("parity: mse_loss and l1_loss match torch.nn.functional", T, float, double) {
  for (const char* c : {"mse_loss", "l1_loss"}) {
    INFO(c);
    const Tensor<T> pred = load<T>(c, "pred"), target = load<T>(c, "target");
    Tensor<T> grad;
    const T loss = std::string(c) == "mse_loss" ? mse_loss(pred, target, &grad) : l1_loss(pred, target, &grad);
    check_scalar(c, "loss", loss);
    check_close(c, "grad_pred", grad);
  }
}

TEST_CASE_TEMPLATE("parity: masked mse_loss matches torch's mse_loss(pred[mask], target[mask])", T, float, double) {
  const char* c = "mse_loss_masked";
  const Tensor<T> pred = load<T>(c, "pred"), target = load<T>(c, "target"), mask = load<T>(c, "mask");
  Tensor<T> grad;
  const T loss = mse_loss(pred, target, &grad, &mask);
  check_scalar(c, "loss", loss);
  check_close(c, "grad_pred", grad);
}

TEST_CASE_TEMPLATE("parity: KL to N(0, I) matches torch (per sample and batch mean, with gradients)", T, float,
                   double) {
  const char* c = "kl_standard_normal";
  const Tensor<T> mu = load<T>(c, "mu"), logvar = load<T>(c, "logvar");
  Tensor<T> gmu, glogvar;
  const T loss = kl_standard_normal(mu, logvar, &gmu, &glogvar);
  check_scalar(c, "loss", loss);
  check_close(c, "grad_mu", gmu);
  check_close(c, "grad_logvar", glogvar);
  check_close(c, "kl_per_sample", kl_standard_normal_rows(mu, logvar));
}

TEST_CASE_TEMPLATE("parity: reparameterize and its backward match torch autograd", T, float, double) {
  const char* c = "reparameterize";
  const Tensor<T> mu = load<T>(c, "mu"), logvar = load<T>(c, "logvar"), eps = load<T>(c, "eps");
  Tensor<T> z;
  reparameterize(mu, logvar, eps, z);
  check_close(c, "z", z);
  const Tensor<T> gz = load<T>(c, "grad_z");
  Tensor<T> gmu, glogvar;
  reparameterize_backward(mu, logvar, eps, gz, &gmu, &glogvar);
  check_close(c, "grad_mu", gmu);
  check_close(c, "grad_logvar", glogvar);
}

}  // namespace test_parity_loss
