#include <granular/chute.hpp>

int main() {
    granular::ChuteParameters c = granular::ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    auto sim = granular::make_chute_simulation(c);
    sim.run(10);
    return sim.particles().size() > 0 ? 0 : 1;
}
