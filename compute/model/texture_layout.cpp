#include "model/texture_layout.h"

namespace btf {

TextureLayout texture_layout(const ModelFile& model) {
    TextureLayout layout;
    layout.shape = model.shape;
    const uint32_t K = model.shape.modes;
    for (uint32_t j = 0; j < model.shape.lobes; ++j) {
        const std::size_t plane = 1 + std::size_t{j} * (1 + K);
        bool live = false;
        for (const ModelLevel& level : model.levels) {
            const std::size_t texels = std::size_t{level.width} * level.height;
            const float* f = level.planes.data() + plane * texels * 4;
            for (std::size_t t = 0; t < texels && !live; ++t) live = f[4 * t] != 0 || f[4 * t + 1] != 0 || f[4 * t + 2] != 0;
            if (live) break;
        }
        if (live) layout.live_lobes.push_back(j);
    }
    layout.shape.lobes = uint32_t(layout.live_lobes.size());
    layout.planes.push_back(0);
    for (uint32_t j : layout.live_lobes)
        for (uint32_t p = 0; p <= K; ++p) layout.planes.push_back(uint32_t(1 + j * (1 + K) + p));
    return layout;
}

}  // namespace btf
