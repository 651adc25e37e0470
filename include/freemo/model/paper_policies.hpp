// The default policies: the paper model "(A)" of FreeMo (CVPR 2022), layer by layer as the official Oct-2021 release
// (nets/Core.py, seq_encoder.py, latent_encoder.py, latent_decoder.py, seq_decoder.py, audio2pose.py; README command
// `--audio_decoding --normalization --noise_size 512`, dec_interaction 'add', T_layer_norm 1). Sizes are template
// parameters; presets.hpp instantiates them at the paper's sizes (21,790,424 parameters) and at small ones.
//
//   LstmMotionEncoder   f_enc (RecurrentMotionEncoder over nn::LSTM): LSTM(P -> H) on the time-major chunk, last output -> Linear(H -> C + S) = e;
//                       content = e[:, :C], style = LayerNorm(S)(e[:, C:])                 (paper eq. 1, Fig. 2)
//   ResPosteriorEncoder h_enc: LN(S)(fut_style - his_style) -> ResBlock(S, F) + LN(F) -> mu, logvar = Linear(F -> L)
//   AddLatentDecoder    h_dec ('add'): zm = LN(Linear(L -> S)(z));
//                       T = LN_prev(Linear(S -> S)(LN(S)(ResBlock(2S, S)(cat[zm, his_style]))));
//                       s_new = LN_post(his_style + T); code = cat[his_content, s_new] -> ResBlock(C + S, F) + LN(F)
//                       -> h0 = tanh(Linear(F -> H)), c0 = Linear(F -> H); decoder input s_new.
//                       Reconstruction path: code = cat[content, style] of the chunk's own embedding, same layers,
//                       decoder input = style.
//   LstmMotionDecoder   f_dec: LSTM(S -> H) fed the same input at every step from (h0, c0) (its input projection
//                       computed once, nn::LSTM::forward_repeated); Linear(H -> P) per step
//   StandardNormalPrior z ~ N(0, I) (L dims), the paper's prior (eq. 5)
//   Audio2Pose          G_r: 3 x [ReflPad(2), Conv1d k7, LeakyReLU(0.2), AvgPool(2, 2)], then [Up x2, ReflPad(3),
//                       Conv k7, Dropout(0.2), LeakyReLU(0.2)] x 2 and [Up(size = steps), ReflPad(3), Conv k7]
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

#include "freemo/core/random.hpp"
#include "freemo/model/concepts.hpp"
#include "freemo/model/losses.hpp"
#include "freemo/model/parts.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/dropout.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/norm.hpp"
#include "freemo/nn/pad.hpp"
#include "freemo/nn/pool.hpp"
#include "freemo/nn/residual.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/nn/upsample.hpp"

namespace freemo::model {

// ---- f_enc ----------------------------------------------------------------------------------------------------------

/// f_enc of the paper model (Oct-2021 nets/seq_encoder.py) over any one-layer recurrent nn layer `RnnLayer`
/// (nn::LSTM in the paper, nn::GRU works): names rnn.*, fc.*, style_norm.*.
template <class RnnLayer, std::size_t C, std::size_t S>
struct RecurrentMotionEncoder {
  using T = typename RnnLayer::scalar_type;
  using scalar_type = T;
  static constexpr std::size_t P = RnnLayer::input_size, H = RnnLayer::hidden_size;
  static constexpr std::size_t pose_dim = P, hidden_dim = H, content_dim = C, style_dim = S, embed_dim = C + S;
  using Rnn = RnnLayer;
  using Fc = nn::Linear<H, C + S, T>;
  using Norm = nn::LayerNorm<S, T>;
  Rnn rnn{};
  Fc fc{};
  Norm style_norm{};
  /// The parts, declared once: offsets, names and initialisation come from this list.
  using members = detail::Members<detail::Member<"rnn", &RecurrentMotionEncoder::rnn>, detail::Member<"fc", &RecurrentMotionEncoder::fc>, detail::Member<"style_norm", &RecurrentMotionEncoder::style_norm>>;
  static constexpr auto off = members::param_offsets;
  static constexpr std::size_t parameter_count = members::parameter_count;
  static constexpr std::size_t buffer_count = members::buffer_count;

  struct workspace_type {
    typename Rnn::workspace_type rnn;
    typename Norm::workspace_type norm;
    nn::NoWorkspace fc;
    Tensor<T> x, y, last, raw, style_raw, style, g_style, g_style_raw, g_raw, g_last, g_y, g_x;
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "RecurrentMotionEncoder<" + nn::layer_type_name<RnnLayer>() + "," + std::to_string(C) + "," +
             std::to_string(S) + ">";
    }();
    return name;
  }
  void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
  void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }

  /// motion (B, P, T) -> e (B, C + S), the style half normalised.
  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& motion, Tensor<T>& e, workspace_type& ws) const {
    if (motion.dimension() != 3 || motion.shape()[1] != P || motion.shape()[2] == 0)
      require_shape(type_name(), "motion", motion, {0, P, 1});
    const std::size_t B = motion.shape()[0], L = motion.shape()[2];
    detail::to_time_major(motion, ws.x);
    rnn.forward(ctx.child(0), w.at(off[0], 0), ws.x, ws.y, ws.rnn);
    ensure_shape(ws.last, {B, H});
    as_matrix(ws.last) = as_matrix(ws.y).bottomRows(static_cast<Eigen::Index>(B));
    (void)L;
    fc.forward(ctx.child(1), w.at(off[1], 0), ws.last, ws.raw, ws.fc);
    detail::take_columns(ws.raw, C, S, ws.style_raw);
    style_norm.forward(ctx.child(2), w.at(off[2], 0), ws.style_raw, ws.style, ws.norm);
    ensure_shape(e, {B, C + S});
    as_matrix(e).leftCols(static_cast<Eigen::Index>(C)) = as_matrix(ws.raw).leftCols(static_cast<Eigen::Index>(C));
    as_matrix(e).rightCols(static_cast<Eigen::Index>(S)) = as_matrix(ws.style);
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& motion, const Tensor<T>&, const Tensor<T>& ge,
                Tensor<T>* gmotion, workspace_type& ws) const {
    const std::size_t B = motion.shape()[0];
    require_shape(type_name(), "embedding gradient", ge, {B, C + S});
    detail::take_columns(ge, C, S, ws.g_style);
    style_norm.backward(w.at(off[2], 0), grads + off[2], ws.style_raw, ws.style, ws.g_style, &ws.g_style_raw,
                        ws.norm);
    ensure_shape(ws.g_raw, {B, C + S});
    as_matrix(ws.g_raw).leftCols(static_cast<Eigen::Index>(C)) = as_matrix(ge).leftCols(static_cast<Eigen::Index>(C));
    as_matrix(ws.g_raw).rightCols(static_cast<Eigen::Index>(S)) = as_matrix(ws.g_style_raw);
    fc.backward(w.at(off[1], 0), grads + off[1], ws.last, ws.raw, ws.g_raw, &ws.g_last, ws.fc);
    ensure_shape_like(ws.g_y, ws.y);
    ws.g_y.fill(T(0));
    as_matrix(ws.g_y).bottomRows(static_cast<Eigen::Index>(B)) = as_matrix(ws.g_last);
    rnn.backward(w.at(off[0], 0), grads + off[0], ws.x, ws.y, ws.g_y, gmotion ? &ws.g_x : nullptr, ws.rnn);
    if (gmotion) detail::to_batch_major(ws.g_x, *gmotion);
  }
};

/// The paper's f_enc: LSTM(P -> H).
template <std::size_t P, std::size_t H, std::size_t C, std::size_t S, class T = float>
using LstmMotionEncoder = RecurrentMotionEncoder<nn::LSTM<P, H, T>, C, S>;

// ---- h_enc ----------------------------------------------------------------------------------------------------------

/// h_enc of the paper model (Oct-2021 nets/latent_encoder.py, latent_fc_layers 1): names input_norm.*,
/// body.0.* (ResBlock), body.1.* (LayerNorm), mu.*, logvar.*.
template <std::size_t S, std::size_t F, std::size_t L, class T = float>
struct ResPosteriorEncoder {
  using scalar_type = T;
  static constexpr std::size_t style_dim = S, latent_dim = L, fc_dim = F;
  using InNorm = nn::LayerNorm<S, T>;
  using Body = nn::Sequential<nn::ResBlock<S, F, T>, nn::LayerNorm<F, T>>;
  using Head = nn::Linear<F, L, T>;
  InNorm input_norm{};
  Body body{};
  Head mu{};
  Head logvar{};
  /// The parts, declared once: offsets, names and initialisation come from this list.
  using members = detail::Members<detail::Member<"input_norm", &ResPosteriorEncoder::input_norm>, detail::Member<"body", &ResPosteriorEncoder::body>, detail::Member<"mu", &ResPosteriorEncoder::mu>, detail::Member<"logvar", &ResPosteriorEncoder::logvar>>;
  static constexpr auto off = members::param_offsets;
  static constexpr std::size_t parameter_count = members::parameter_count;
  static constexpr std::size_t buffer_count = members::buffer_count;

  struct workspace_type {
    typename InNorm::workspace_type in_norm;
    typename Body::workspace_type body;
    nn::NoWorkspace head;
    Tensor<T> d, n, h, mu, logvar, g_h, g_h2, g_n, g_d;
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "ResPosteriorEncoder<" + std::to_string(S) + "," + std::to_string(F) + "," + std::to_string(L) + ">";
    }();
    return name;
  }
  void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
  void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& his, const Tensor<T>& fut, Tensor<T>& mu_out,
               Tensor<T>& logvar_out, workspace_type& ws) const {
    require_last_dim(type_name(), "history style", his, S);
    require_same_shape(type_name(), "future style", fut, "history style", his);
    ensure_shape_like(ws.d, his);
    as_vector(ws.d) = as_vector(fut) - as_vector(his);
    input_norm.forward(ctx.child(0), w.at(off[0], 0), ws.d, ws.n, ws.in_norm);
    body.forward(ctx.child(1), w.at(off[1], 0), ws.n, ws.h, ws.body);
    mu.forward(ctx.child(2), w.at(off[2], 0), ws.h, mu_out, ws.head);
    logvar.forward(ctx.child(3), w.at(off[3], 0), ws.h, logvar_out, ws.head);
    ws.mu = mu_out;
    ws.logvar = logvar_out;
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& g_mu, const Tensor<T>& g_logvar, Tensor<T>* g_his,
                Tensor<T>* g_fut, workspace_type& ws) const {
    require_same_shape(type_name(), "mu gradient", g_mu, "mu", ws.mu);
    require_same_shape(type_name(), "logvar gradient", g_logvar, "logvar", ws.logvar);
    mu.backward(w.at(off[2], 0), grads + off[2], ws.h, ws.mu, g_mu, &ws.g_h, ws.head);
    logvar.backward(w.at(off[3], 0), grads + off[3], ws.h, ws.logvar, g_logvar, &ws.g_h2, ws.head);
    as_vector(ws.g_h) += as_vector(ws.g_h2);
    body.backward(w.at(off[1], 0), grads + off[1], ws.n, ws.h, ws.g_h, &ws.g_n, ws.body);
    input_norm.backward(w.at(off[0], 0), grads + off[0], ws.d, ws.n, ws.g_n, &ws.g_d, ws.in_norm);
    if (g_fut) *g_fut = ws.g_d;
    if (g_his) {
      ensure_shape_like(*g_his, ws.g_d);
      as_vector(*g_his) = -as_vector(ws.g_d);
    }
  }
};

// ---- h_dec ----------------------------------------------------------------------------------------------------------

/// h_dec of the paper model, interaction 'add' with T_layer_norm (Oct-2021 nets/latent_decoder.py, dec_fc_layers 1).
/// Names: map_noise.{0 Linear, 1 LayerNorm}, transition.{0 ResBlock, 1 LayerNorm, 2 Linear, 3 LayerNorm (LN_prev)},
/// post_norm (LN_post), code.{0 ResBlock, 1 LayerNorm}, h_fc, c_fc.
template <std::size_t L, std::size_t C, std::size_t S, std::size_t F, std::size_t H, class T = float>
struct AddLatentDecoder {
  using scalar_type = T;
  static constexpr std::size_t latent_dim = L, content_dim = C, style_dim = S, fc_dim = F, hidden_dim = H;
  using MapNoise = nn::Sequential<nn::Linear<L, S, T>, nn::LayerNorm<S, T>>;
  using Transition =
      nn::Sequential<nn::ResBlock<2 * S, S, T>, nn::LayerNorm<S, T>, nn::Linear<S, S, T>, nn::LayerNorm<S, T>>;
  using PostNorm = nn::LayerNorm<S, T>;
  using Code = nn::Sequential<nn::ResBlock<C + S, F, T>, nn::LayerNorm<F, T>>;
  using StateFc = nn::Linear<F, H, T>;
  MapNoise map_noise{};
  Transition transition{};
  PostNorm post_norm{};
  Code code{};
  StateFc h_fc{};
  StateFc c_fc{};
  /// The parts, declared once: offsets, names and initialisation come from this list.
  using members = detail::Members<detail::Member<"map_noise", &AddLatentDecoder::map_noise>, detail::Member<"transition", &AddLatentDecoder::transition>, detail::Member<"post_norm", &AddLatentDecoder::post_norm>, detail::Member<"code", &AddLatentDecoder::code>, detail::Member<"h_fc", &AddLatentDecoder::h_fc>, detail::Member<"c_fc", &AddLatentDecoder::c_fc>>;
  static constexpr auto off = members::param_offsets;
  static constexpr std::size_t parameter_count = members::parameter_count;
  static constexpr std::size_t buffer_count = members::buffer_count;

  struct workspace_type {
    typename MapNoise::workspace_type map;
    typename Transition::workspace_type trans;
    typename PostNorm::workspace_type post;
    typename Code::workspace_type code;
    nn::NoWorkspace fc;
    bool recon = false;
    Tensor<T> z, zm, his_content, his_style, cat, t, pre, s_new, code_in, h, h_pre, c;
    Tensor<T> g_h_pre, g_h, g_h2, g_code_in, g_s_new, g_pre, g_cat, g_zm, g_style, scratch_h, scratch_c;
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "AddLatentDecoder<" + std::to_string(L) + "," + std::to_string(C) + "," + std::to_string(S) + "," +
             std::to_string(F) + "," + std::to_string(H) + ">";
    }();
    return name;
  }
  void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
  void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }

  /// z (B, L), his_embedding (B, C + S) -> the decoder's initial state and input s_new.
  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& z, const Tensor<T>& his, DecoderCode<T>& out,
               workspace_type& ws) const {
    const bool fits = z.dimension() == 2 && z.shape()[1] == L && his.dimension() == 2 &&
                      his.shape()[0] == z.shape()[0] && his.shape()[1] == C + S;
    if (!fits) {  // the name is built only for the message
      require_last_dim(type_name(), "z", z, L);
      require_shape(type_name(), "history embedding", his, {z.shape()[0], C + S});
    }
    ws.recon = false;
    ws.z = z;
    detail::take_columns(his, 0, C, ws.his_content);
    detail::take_columns(his, C, S, ws.his_style);
    map_noise.forward(ctx.child(0), w.at(off[0], 0), z, ws.zm, ws.map);
    detail::concat_columns(ws.zm, ws.his_style, ws.cat);
    transition.forward(ctx.child(1), w.at(off[1], 0), ws.cat, ws.t, ws.trans);
    ensure_shape_like(ws.pre, ws.t);
    as_vector(ws.pre) = as_vector(ws.his_style) + as_vector(ws.t);
    post_norm.forward(ctx.child(2), w.at(off[2], 0), ws.pre, ws.s_new, ws.post);
    detail::concat_columns(ws.his_content, ws.s_new, ws.code_in);
    state_forward(ctx, w, out, ws);
    out.input = ws.s_new;
  }

  void backward(Weights<T> w, T* grads, const DecoderCode<T>& g, Tensor<T>* g_z, Tensor<T>* g_his,
                workspace_type& ws) const {
    if (ws.recon) throw value_error(type_name() + ": backward after reconstruct; call reconstruct_backward");
    state_backward(w, grads, g, ws);
    // code_in = [his_content | s_new]
    detail::take_columns(ws.g_code_in, C, S, ws.g_s_new);
    const Tensor<T>& g_in = detail::or_zeros_like(g.input, ws.s_new, ws.scratch_h);
    as_vector(ws.g_s_new) += as_vector(g_in);
    post_norm.backward(w.at(off[2], 0), grads + off[2], ws.pre, ws.s_new, ws.g_s_new, &ws.g_pre, ws.post);
    transition.backward(w.at(off[1], 0), grads + off[1], ws.cat, ws.t, ws.g_pre, &ws.g_cat, ws.trans);
    detail::take_columns(ws.g_cat, 0, S, ws.g_zm);
    detail::take_columns(ws.g_cat, S, S, ws.g_style);
    as_vector(ws.g_style) += as_vector(ws.g_pre);
    map_noise.backward(w.at(off[0], 0), grads + off[0], ws.z, ws.zm, ws.g_zm, g_z, ws.map);
    if (g_his) {
      ensure_shape(*g_his, {ws.g_code_in.shape()[0], C + S});
      as_matrix(*g_his).leftCols(static_cast<Eigen::Index>(C)) =
          as_matrix(ws.g_code_in).leftCols(static_cast<Eigen::Index>(C));
      as_matrix(*g_his).rightCols(static_cast<Eigen::Index>(S)) = as_matrix(ws.g_style);
    }
  }

  /// Reconstruction path: embedding (B, C + S) -> state from the same code layers, decoder input = style.
  void reconstruct(const Context& ctx, Weights<T> w, const Tensor<T>& embedding, DecoderCode<T>& out,
                   workspace_type& ws) const {
    if (embedding.dimension() != 2 || embedding.shape()[1] != C + S)
      require_shape(type_name(), "embedding", embedding, {0, C + S});
    ws.recon = true;
    ws.code_in = embedding;
    state_forward(ctx, w, out, ws);
    detail::take_columns(embedding, C, S, out.input);
  }

  void reconstruct_backward(Weights<T> w, T* grads, const DecoderCode<T>& g, Tensor<T>* g_embedding,
                            workspace_type& ws) const {
    if (!ws.recon) throw value_error(type_name() + ": reconstruct_backward needs a reconstruct forward");
    state_backward(w, grads, g, ws);
    if (g_embedding) {
      *g_embedding = ws.g_code_in;
      const std::size_t B = ws.code_in.shape()[0];
      const Tensor<T>& g_in = detail::or_zeros(g.input, {B, S}, ws.scratch_h);
      as_matrix(*g_embedding).rightCols(static_cast<Eigen::Index>(S)) += as_matrix(g_in);
    }
  }

 private:
  void state_forward(const Context& ctx, Weights<T> w, DecoderCode<T>& out, workspace_type& ws) const {
    code.forward(ctx.child(3), w.at(off[3], 0), ws.code_in, ws.h, ws.code);
    h_fc.forward(ctx.child(4), w.at(off[4], 0), ws.h, ws.h_pre, ws.fc);
    c_fc.forward(ctx.child(5), w.at(off[5], 0), ws.h, ws.c, ws.fc);
    ensure_shape_like(out.state.h, ws.h_pre);
    as_vector(out.state.h) = as_vector(ws.h_pre).array().tanh().matrix();
    out.state.c = ws.c;
  }
  void state_backward(Weights<T> w, T* grads, const DecoderCode<T>& g, workspace_type& ws) const {
    const Tensor<T>& gh = detail::or_zeros_like(g.state.h, ws.h_pre, ws.scratch_h);
    ensure_shape_like(ws.g_h_pre, ws.h_pre);
    {
      auto th = as_vector(ws.h_pre).array().tanh();
      as_vector(ws.g_h_pre) = (as_vector(gh).array() * (T(1) - th * th)).matrix();
    }
    const Tensor<T>& gc = detail::or_zeros_like(g.state.c, ws.h_pre, ws.scratch_c);
    h_fc.backward(w.at(off[4], 0), grads + off[4], ws.h, ws.h_pre, ws.g_h_pre, &ws.g_h, ws.fc);
    c_fc.backward(w.at(off[5], 0), grads + off[5], ws.h, ws.c, gc, &ws.g_h2, ws.fc);
    as_vector(ws.g_h) += as_vector(ws.g_h2);
    code.backward(w.at(off[3], 0), grads + off[3], ws.code_in, ws.h, ws.g_h, &ws.g_code_in, ws.code);
  }
};

// ---- f_dec ----------------------------------------------------------------------------------------------------------

/// f_dec of the paper model (Oct-2021 nets/seq_decoder.py): LSTM(I -> H) from (h0, c0), the same input at every
/// step, Linear(H -> P) per step. Names rnn.*, out.*.
template <std::size_t I, std::size_t H, std::size_t P, class T = float>
struct LstmMotionDecoder {
  using scalar_type = T;
  static constexpr std::size_t input_dim = I, hidden_dim = H, pose_dim = P;
  using Rnn = nn::LSTM<I, H, T>;
  using Out = nn::Linear<H, P, T>;
  Rnn rnn{};
  Out out{};
  /// The parts, declared once: offsets, names and initialisation come from this list.
  using members = detail::Members<detail::Member<"rnn", &LstmMotionDecoder::rnn>, detail::Member<"out", &LstmMotionDecoder::out>>;
  static constexpr auto off = members::param_offsets;
  static constexpr std::size_t parameter_count = members::parameter_count;
  static constexpr std::size_t buffer_count = members::buffer_count;

  struct workspace_type {
    typename Rnn::workspace_type rnn;
    nn::NoWorkspace fc;
    Tensor<T> x, y, proj, g_proj, g_y;  ///< x: the (B, I) input given at every step
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "LstmMotionDecoder<" + std::to_string(I) + "," + std::to_string(H) + "," + std::to_string(P) + ">";
    }();
    return name;
  }
  void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
  void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }

  void forward(const Context& ctx, Weights<T> w, const DecoderCode<T>& code, std::size_t steps, Tensor<T>& motion,
               workspace_type& ws) const {
    if (code.input.dimension() != 2 || code.input.shape()[1] != I)
      require_shape(type_name(), "decoder input", code.input, {0, I});
    if (steps == 0) throw value_error(type_name() + ": steps must be positive");
    ws.x = code.input;  // the same input at every step: its projection is computed once (LSTM::forward_repeated)
    rnn.forward_repeated(ctx.child(0), w.at(off[0], 0), ws.x, steps, &code.state, ws.y, nullptr, ws.rnn);
    out.forward(ctx.child(1), w.at(off[1], 0), ws.y, ws.proj, ws.fc);
    detail::to_batch_major(ws.proj, motion);
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& g_motion, DecoderCode<T>& g_code, workspace_type& ws) const {
    const std::size_t steps = ws.y.shape()[0], B = ws.y.shape()[1];
    require_shape(type_name(), "motion gradient", g_motion, {B, P, steps});
    detail::to_time_major(g_motion, ws.g_proj);
    out.backward(w.at(off[1], 0), grads + off[1], ws.y, ws.proj, ws.g_proj, &ws.g_y, ws.fc);
    // d(loss)/d(input) is the sum over the steps, formed inside backward_repeated
    rnn.backward_repeated(w.at(off[0], 0), grads + off[0], ws.x, ws.y, ws.g_y, nullptr, &g_code.input,
                          &g_code.state, ws.rnn);
  }
};

// ---- prior ----------------------------------------------------------------------------------------------------------

/// z ~ N(0, I): the paper's prior (eq. 5); at inference the official code draws `randn_like(his_style)`. Its
/// divergence is the closed-form KL of N(mu, exp(logvar)) from N(0, I), mean over the batch, with the official
/// tolerance gate (0 unless some sample's KL exceeds `options.tolerance`; official src/losses/losses.py KLLoss).
template <std::size_t L, class T = float>
struct StandardNormalPrior {
  using scalar_type = T;
  static constexpr std::size_t latent_dim = L;
  static std::string type_name() { return "StandardNormalPrior<" + std::to_string(L) + ">"; }
  void sample(Weights<T>, Tensor<T>& z, std::size_t batch, Rng& rng) const {
    ensure_shape(z, {batch, L});
    for (auto& v : z) v = static_cast<T>(rng.normal());
  }
  T divergence(Weights<T>, const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>&,
               const DivergenceOptions& options, DivergenceGradients<T>* g, T*) const {
    if (g && detail::holds_values(g->z)) g->z = Tensor<T>();  // empty: this divergence does not use the draw
    return gated_kl(mu, logvar, options.tolerance, g ? &g->mu : nullptr, g ? &g->logvar : nullptr);
  }
};

// ---- G_r ------------------------------------------------------------------------------------------------------------

/// G_r of the paper model (Oct-2021 nets/audio2pose.py, augmentation off): audio (B, A, La) -> (B, P, Steps).
/// The flat nn.Sequential of the official module, names net.<index>.* (conv layers at 1, 5, 9, 14, 19, 24).
template <std::size_t A, std::size_t C1, std::size_t C2, std::size_t C3, std::size_t D1, std::size_t D2,
          std::size_t P, std::size_t Steps, class T = float>
struct Audio2Pose {
  using scalar_type = T;
  static constexpr std::size_t audio_dim = A, pose_dim = P, steps = Steps;
  template <std::size_t I, std::size_t O>
  using Conv = nn::Conv1d<I, O, 7, 1, 0, nn::PadMode::zeros, T>;
  using Net = nn::Sequential<                                                                        //
      nn::ReflectionPad1d<2, 2, T>, Conv<A, C1>, nn::LeakyReLU<T>, nn::AvgPool1d<2, 2, 0, T>,        // 0-3
      nn::ReflectionPad1d<2, 2, T>, Conv<C1, C2>, nn::LeakyReLU<T>, nn::AvgPool1d<2, 2, 0, T>,       // 4-7
      nn::ReflectionPad1d<2, 2, T>, Conv<C2, C3>, nn::LeakyReLU<T>, nn::AvgPool1d<2, 2, 0, T>,       // 8-11
      nn::UpsampleBy<2, T>, nn::ReflectionPad1d<3, 3, T>, Conv<C3, D1>, nn::Dropout<T>, nn::LeakyReLU<T>,  // 12-16
      nn::UpsampleBy<2, T>, nn::ReflectionPad1d<3, 3, T>, Conv<D1, D2>, nn::Dropout<T>, nn::LeakyReLU<T>,  // 17-21
      nn::UpsampleTo<Steps, T>, nn::ReflectionPad1d<3, 3, T>, Conv<D2, P>>;                          // 22-24
  static constexpr std::size_t parameter_count = Net::parameter_count;
  using workspace_type = typename Net::workspace_type;

  Net net = make_net();

  static Net make_net() {
    Net n;
    const nn::LeakyReLU<T> lrelu{T(0.2)};
    n.template get<2>() = lrelu;
    n.template get<6>() = lrelu;
    n.template get<10>() = lrelu;
    n.template get<16>() = lrelu;
    n.template get<21>() = lrelu;
    n.template get<15>() = nn::Dropout<T>{T(0.2), true};
    n.template get<20>() = nn::Dropout<T>{T(0.2), true};
    return n;
  }

  static std::string type_name() { return "Audio2Pose<" + std::to_string(A) + "," + std::to_string(P) + ">"; }
  void describe(ParameterTable& t, const Scope& s) const { detail::describe_at(net, t, s, "net", 0); }
  void initialize(T* p, T*, Rng& rng) const { detail::initialize_at(net, p, rng, 0); }
  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& audio, Tensor<T>& y, workspace_type& ws) const {
    if (audio.dimension() != 3 || audio.shape()[1] != A) require_shape(type_name(), "audio", audio, {0, A, 0});
    net.forward(ctx, w, audio, y, ws);
  }
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    net.backward(w, grads, x, y, gy, gx, ws);
  }
};

}  // namespace freemo::model
