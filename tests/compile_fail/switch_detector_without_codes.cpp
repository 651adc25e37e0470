// Must not compile: an offline switch detector whose codes take the audio instead of the number of chunks.
#include <vector>

#include "freemo/model/switch.hpp"

struct AudioCodes {
  std::vector<int> codes(const std::vector<float>&) const { return {1}; }
};

static_assert(freemo::model::check_switch_detector<AudioCodes>());

int main() { return 0; }
