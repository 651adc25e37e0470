// Optimisers, gradient clipping and learning-rate schedules, in one include.
#pragma once

#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"
#include "freemo/optim/schedule.hpp"
#include "freemo/optim/sgd.hpp"
