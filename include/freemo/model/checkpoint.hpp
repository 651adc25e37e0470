// Checkpoints of a FreeMo model: a model::Parameters is an nn::ParameterStore, so it is saved and loaded by the kit's
// one checkpoint path (io/checkpoint.hpp: versioned, checksummed, written atomically; parameters and running
// statistics by their state_dict names, a strict load back: the role of torch.save(model.state_dict()) /
// load_state_dict(strict=True); official trainer/Trainer.py saves ckpt-<epoch>.pth). The names below are that path,
// under freemo::model.
#pragma once

#include "freemo/io/checkpoint.hpp"
#include "freemo/model/freemo.hpp"

namespace freemo::model {

using io::load;
using io::load_into;
using io::make_checkpoint;
using io::save;

}  // namespace freemo::model
