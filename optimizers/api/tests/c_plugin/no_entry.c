/* A real shared library that is not a plugin: it lacks gfsclik_optimizer_entry. */
int not_a_plugin(int x);
int not_a_plugin(int x) { return x + 1; }
