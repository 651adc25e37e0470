// PyTorch parity of LSTM and GRU: zero initial state through the layer contract, and a given initial state with
// gradients from the final state and to the initial state through the extended forward/backward, against the
// goldens of tests/reference/make_goldens.py (float and double; tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include <string>

#include "freemo/nn/gru.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/recurrent.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_recurrent {

using namespace freemo;
using namespace freemo::nn;
using namespace freemo::golden;

namespace {

/// The extended forward and backward of a recurrent layer against one golden case. With `with_state`, h0 (and c0)
/// are given and loss = sum(y * gy) + sum(hT * ghT) (+ sum(cT * gcT)); without, the state starts at zero, the loss
/// reads y only, and the final state is still compared.
template <class Net>
void check_recurrent_case(const std::string& c, bool with_state) {
  using T = typename Net::scalar_type;
  constexpr bool lstm = std::is_same_v<Net, LSTM<Net::input_size, Net::hidden_size, T>>;
  INFO("golden case " << c << " in " << std::string(scalar_name<T>()));
  Model<Net> model(Net{}, 3);
  load_parameters(model, c);
  const Tensor<T> x = load<T>(c, "input");
  RecurrentState<T> initial, final_state;
  if (with_state) {
    initial.h = load<T>(c, "h0");
    if constexpr (lstm) initial.c = load<T>(c, "c0");
  }
  Tensor<T> y;
  workspace_t<Net> ws;
  model.net().forward(Context{}, model.weights(), x, with_state ? &initial : nullptr, y, &final_state, ws);
  check_close(c, "output", y);
  check_close(c, "hT", final_state.h);
  if constexpr (lstm) check_close(c, "cT", final_state.c);

  const Tensor<T> gy = load<T>(c, "grad_output");
  RecurrentState<T> grad_final, grad_initial;
  if (with_state) {
    grad_final.h = load<T>(c, "grad_hT");
    if constexpr (lstm) grad_final.c = load<T>(c, "grad_cT");
  }
  Tensor<T> gx;
  model.zero_grad();
  model.net().backward(model.weights(), model.gradients().data(), x, y, gy, with_state ? &grad_final : nullptr, &gx,
                       with_state ? &grad_initial : nullptr, ws);
  check_close(c, "grad_input", gx);
  check_parameter_gradients(model, c);
  if (with_state) {
    check_close(c, "grad_h0", grad_initial.h);
    if constexpr (lstm) check_close(c, "grad_c0", grad_initial.c);
  }
}

}  // namespace

TEST_CASE_TEMPLATE("parity: LSTM matches torch.nn.LSTM with a given initial state and state gradients", T, float,
                   double) {
  check_recurrent_case<LSTM<5, 6, T>>("lstm_state", true);
  check_recurrent_case<LSTM<5, 6, T>>("lstm_zero_state", false);
  check_layer_case<LSTM<5, 6, T>>("lstm_zero_state");  // the Layer-contract forward/backward (zero state)
}

TEST_CASE_TEMPLATE("parity: GRU matches torch.nn.GRU with a given initial state and state gradients", T, float,
                   double) {
  check_recurrent_case<GRU<5, 6, T>>("gru_state", true);
  check_recurrent_case<GRU<5, 6, T>>("gru_zero_state", false);
  check_layer_case<GRU<5, 6, T>>("gru_zero_state");
}

}  // namespace test_parity_recurrent
