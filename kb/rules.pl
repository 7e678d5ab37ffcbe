:- module(kb_rules, []).
:- use_module(ops, [op(_, _, _)]).

:- dynamic instruction/2,            % Instruction, syntax(Words)
           prec/2,                   % Instruction, Conditions
           post/2,                   % Instruction, Effects
           anticipated/1,            % Condition
           sensed_attribute/1,       % Attribute
           watched_during/1,         % Attribute
           tolerance/2,              % Attribute, SettingName
           robot_command/2,          % Instruction, Command:dict
           sensor_rule/3,            % Name, if Data then Conclusion, VarNames
           recovery_rule/3,          % Name, to_obtain G when S do R, VarNames
           knowing_that/1,           % Fact
           compound_action/2,        % Action, Steps
           wording/2,                % Fact, Words: how a fact is said to a user
           fact_form/1.              % Fact with the kind of each value: arm = place

/** <module> Where the knowledge lives

This module holds every clause of the knowledge base: the semantics of the
robot language, sensor rules, recovery rules and "knowing that" background
knowledge. It has no code of its own and imports nothing: kb_rulebase
fills it (from default_rules.pl and from users) with clauses whose bodies
are compiled against the rule vocabulary (kb_vocabulary), every goal
module-qualified, and the reasoning modules query it.
*/
