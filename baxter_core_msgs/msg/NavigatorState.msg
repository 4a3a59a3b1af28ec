string[] button_names
bool[] buttons
uint8   wheel
string[] light_names
bool[] lights
