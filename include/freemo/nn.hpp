// Every layer, composite, loss and the model wrapper of the neural-network core, in one include.
#pragma once

#include "freemo/nn/activation.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/dropout.hpp"
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/gru.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/norm.hpp"
#include "freemo/nn/pad.hpp"
#include "freemo/nn/pool.hpp"
#include "freemo/nn/residual.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/nn/upsample.hpp"
