// Checkpoints of a FreeMo model: its one parameter buffer as the named tensors of a freemo::io checkpoint
// (io/checkpoint.hpp: versioned, checksummed, written atomically), and the strict load back (the role of
// torch.save(model.state_dict()) / load_state_dict(strict=True); official trainer/Trainer.py saves ckpt-<epoch>.pth).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/io/checkpoint.hpp"
#include "freemo/model/freemo.hpp"

namespace freemo::model {

/// The parameters of `model` as a checkpoint (model type = Net::type_name()), with `metadata` and `extra` tensors.
template <class Net>
io::Checkpoint make_checkpoint(const Parameters<Net>& model, std::map<std::string, std::string> metadata = {},
                               std::vector<io::StoredTensor> extra = {}) {
  using T = typename Net::scalar_type;
  io::Checkpoint ckpt{Net::type_name(), std::move(metadata), {}};
  for (const auto& info : model.table().parameters)
    ckpt.tensors.push_back(io::StoredTensor::from(info.name, io::TensorKind::parameter, info.shape,
                                                  std::span<const T>(model.parameters()).subspan(info.offset,
                                                                                                 info.size())));
  for (auto& t : extra) {
    if (t.kind != io::TensorKind::extra)
      throw value_error("checkpoint: extra tensor '" + t.name + "' must have kind extra");
    ckpt.tensors.push_back(std::move(t));
  }
  return ckpt;
}

template <class Net>
void save(const Parameters<Net>& model, const std::filesystem::path& path,
          std::map<std::string, std::string> metadata = {}, std::vector<io::StoredTensor> extra = {}) {
  io::save_checkpoint(path, make_checkpoint(model, std::move(metadata), std::move(extra)));
}

/// Copies the checkpoint's parameters into `model` after checking model type, names, kinds, shapes and scalar types;
/// on any mismatch throws format_error listing the problems and leaves `model` unchanged.
template <class Net>
void load_into(Parameters<Net>& model, const io::Checkpoint& ckpt, std::string_view source = "(in memory)") {
  using T = typename Net::scalar_type;
  const std::string where = "checkpoint '" + std::string(source) + "'";
  if (ckpt.model_type != Net::type_name())
    throw format_error(where + " holds a model of type '" + ckpt.model_type + "', this model is '" +
                       Net::type_name() + "'");
  std::map<std::string_view, const io::StoredTensor*> stored;
  for (const auto& t : ckpt.tensors)
    if (t.kind != io::TensorKind::extra) stored.emplace(t.name, &t);
  std::vector<std::string> problems;
  std::vector<std::pair<const io::StoredTensor*, const nn::TensorInfo*>> copies;
  for (const auto& info : model.table().parameters) {
    const auto it = stored.find(info.name);
    if (it == stored.end()) {
      problems.push_back("parameter '" + info.name + "' is missing");
      continue;
    }
    const io::StoredTensor& t = *it->second;
    stored.erase(it);
    if (t.kind != io::TensorKind::parameter || t.scalar != io::scalar_type_of<T>() || t.shape != info.shape)
      problems.push_back("parameter '" + info.name + "' is " + io::scalar_type_name(t.scalar) + " " +
                         shape_string(t.shape) + " in the file, " + io::scalar_type_name(io::scalar_type_of<T>()) +
                         " " + shape_string(info.shape) + " in the model");
    else
      copies.emplace_back(&t, &info);
  }
  for (const auto& [name, t] : stored) problems.push_back("unexpected tensor '" + std::string(name) + "'");
  if (!problems.empty()) {
    std::string msg = where + " does not fit " + Net::type_name() + ": ";
    for (std::size_t i = 0; i < problems.size(); ++i) msg += (i ? "; " : "") + problems[i];
    throw format_error(msg);
  }
  for (const auto& [t, info] : copies) t->copy_to(model.parameter(info->name));
}

template <class Net>
io::Checkpoint load(Parameters<Net>& model, const std::filesystem::path& path) {
  io::Checkpoint ckpt = io::load_checkpoint(path);
  load_into(model, ckpt, path.string());
  return ckpt;
}

}  // namespace freemo::model
