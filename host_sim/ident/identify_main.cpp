// nldo_identify: PHANToM parameter identification of Appendix B (nldo_sim/ident/cli.hpp).
#include "nldo_sim/ident/cli.hpp"

int main(int argc, char** argv) { return nldo::sim::ident::run_cli(argc, argv); }
