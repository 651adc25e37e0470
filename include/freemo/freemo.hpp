// The whole kit in one include: the neural-network core, optimisers, checkpoints and .npy I/O.
// Include the individual headers instead to keep compile times down.
#pragma once

#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/nn.hpp"
#include "freemo/optim.hpp"
#include "freemo/version.hpp"
